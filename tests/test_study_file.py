"""Study files: the shipped ones load, bad ones are refused in one line naming the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.study.study_file import load_study, set_keys, shipped_studies

GOOD = """[study]
name = "t"
controllers = ["fttpnn", "pid"]
seeds = 4
duration = 0.2
[grid]
"actuator.torque_limit" = [100.0, 200.0]
"fttpnn.K" = [20.0, 30.0, 40.0]
[random]
"plant.mass_scale" = { uniform = [0.7, 1.3] }
"sensor.q_noise" = { normal = [1e-4, 1e-5] }
"disturbance.kind" = { choice = ["none", "sinusoid"] }
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def test_a_study_file_reads_whole(tmp_path: Path) -> None:
    spec = load_study(_write(tmp_path, GOOD))
    assert spec.name == "t" and spec.controllers == ("fttpnn", "pid") and spec.seeds == 4
    assert spec.points == 6 and spec.runs == 48
    assert spec.base.timing.duration == 0.2
    assert [k for k, _ in spec.grid] == ["actuator.torque_limit", "fttpnn.K"]
    assert [d.kind for _, d in spec.random] == ["uniform", "normal", "choice"]


@pytest.mark.parametrize("name", ["robustness", "gains", "period"])
def test_the_shipped_studies_load(name: str) -> None:
    assert name in shipped_studies()
    spec = load_study(name)
    assert spec.runs >= (300 if name == "robustness" else 10)


@pytest.mark.parametrize(
    ("edit", "words", "key"),
    [
        (("[random]", "[randm]"), "unknown section [randm]", "randm"),
        (('seeds = 4', 'seeds = 4\nsed = 1'), "unknown key study.sed", "study.sed"),
        (('"fttpnn.K" = [20.0, 30.0, 40.0]', '"fttpnn.K" = []'), "non-empty list", "grid.fttpnn.K"),
        (('"fttpnn.K" = [20.0, 30.0, 40.0]', '"fttpnn.K" = 30.0'), "non-empty list",
         "grid.fttpnn.K"),
        (("{ uniform = [0.7, 1.3] }", "{ uniform = [1.3, 0.7] }"), "low < high",
         "random.plant.mass_scale"),
        (("{ uniform = [0.7, 1.3] }", "{ gauss = [1, 0.1] }"), "has 'gauss'",
         "random.plant.mass_scale"),
        (("{ uniform = [0.7, 1.3] }", "[0.7, 1.3]"), "expected one of",
         "random.plant.mass_scale"),
        (("{ normal = [1e-4, 1e-5] }", "{ normal = [1e-4, 0.0] }"), "standard deviation",
         "random.sensor.q_noise"),
        (('"actuator.torque_limit"', '"actuator.torqe_limit"'), "unknown key",
         "grid.actuator.torqe_limit"),
        (("[100.0, 200.0]", "[100.0, -5.0]"), "actuator.torque_limit",
         "grid.actuator.torque_limit"),
        (('["fttpnn", "pid"]', '["fttpnn", "lqr"]'), "has 'lqr'", "study.controllers"),
        (("seeds = 4", "seeds = 0"), ">= 1", "study.seeds"),
        (("duration = 0.2", "duration = -1.0"), "study.duration", "study.duration"),
        (('"none", "sinusoid"', '"none", "gust"'), "disturbance.kind",
         "random.disturbance.kind"),
    ],
)  # fmt: skip
def test_a_bad_study_file_is_one_line_naming_the_key(
    tmp_path: Path, edit: tuple[str, str], words: str, key: str
) -> None:
    assert edit[0] in GOOD
    with pytest.raises(ConfigError) as info:
        load_study(_write(tmp_path, GOOD.replace(edit[0], edit[1], 1)))
    assert words in str(info.value) and info.value.key == key
    assert "\n" not in str(info.value)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"study file not found: nope\.toml; give a TOML"):
        load_study("nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'[study]\nname = "caf\xe9"\n')
    with pytest.raises(ConfigError, match="is not UTF-8"):
        load_study(bad)
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_study(_write(tmp_path, "[study\n"))
    with pytest.raises(ConfigError, match=r"more than 1,000,000"):
        load_study(_write(tmp_path, '[study]\nseeds = 2000000\n[grid]\n"fttpnn.K" = [1.0]\n'))


def test_the_base_can_be_a_file_beside_the_study(tmp_path: Path) -> None:
    (tmp_path / "mine.toml").write_text('name = "mine"\n[fttpnn]\nK = 12.0\n')
    spec = load_study(_write(tmp_path, '[study]\nbase = "mine.toml"\n'))
    assert spec.base.fttpnn.K == 12.0 and spec.runs == 1


def test_set_keys_checks_what_it_sets() -> None:
    from fttpnn_pin import paper_scenario

    s = set_keys(paper_scenario(), {"fttpnn.K": 12.0, "seed": 7})
    assert s.fttpnn.K == 12.0 and s.seed == 7
    with pytest.raises(ConfigError):
        set_keys(paper_scenario(), {"fttpnn.K": "x"})


def test_the_command_refuses_a_bad_file_with_exit_2(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD.replace("seeds = 4", "seeds = -1"))
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "study", str(path), "--out", str(tmp_path / "o")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip() == (
        "fttpnn-pin study: error: study.seeds = -1: expected an integer >= 1"
    )
    assert not (tmp_path / "o").exists()
