"""share_meshes: each mesh file embedded once, the scene the same command for command."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import meshcat
import pytest
import umsgpack
from replay_helpers import scene_commands, synthetic_run

from fttpnn_pin.model import robot_data_dir
from fttpnn_pin.viz.replay import plan as replay_plan
from fttpnn_pin.viz.replay import play, scene
from fttpnn_pin.viz.replay.page import MESH_CALL, share_meshes

ASR = robot_data_dir() / "asr_twodof_description" / "urdf" / "TwoDofs.urdf"
MESHES = ASR.parent.parent


def _static_page(urdf: Path) -> str:
    """meshcat's own page for a short synthetic run of ``urdf`` (no sharing)."""
    plan = replay_plan.plan_replay(synthetic_run(duration=1.0, period=0.01, urdf=urdf))
    vis = meshcat.Visualizer(window=scene.StaticWindow())
    viz = scene.build_scene(vis, plan)
    vis.set_animation(scene.make_animation(vis, viz, plan, 30.0))
    return vis.static_html()


@pytest.fixture(scope="module")
def asr_page() -> str:
    return _static_page(ASR)


def test_each_mesh_file_is_embedded_once(asr_page: str) -> None:
    shared = share_meshes(asr_page)
    files = sorted({line.split('filename="')[1].split('"')[0].split("asr_twodof_description/")[1]
                    for line in ASR.read_text().splitlines() if "<mesh" in line})  # fmt: skip
    assert len(files) == 4  # seven visuals, four distinct files
    for name in files:
        text = (MESHES / name).read_text()
        probe = json.dumps(text[len(text) // 2 : len(text) // 2 + 400])[1:-1].replace("</", "<\\/")
        assert shared.count(probe) == 1, name
    unique = sum((MESHES / name).stat().st_size for name in files)
    assert len(shared) < unique + 2_500_000 < len(asr_page)
    assert len(MESH_CALL.findall(shared)) == 7


def test_the_scene_is_the_same_command_for_command(asr_page: str) -> None:
    assert scene_commands(share_meshes(asr_page)) == scene_commands(asr_page)


def test_a_page_without_mesh_files_is_unchanged() -> None:
    from fttpnn_pin.model import paper_urdf

    page = _static_page(paper_urdf())
    assert share_meshes(page) == page


def test_mesh_text_cannot_close_the_script() -> None:
    command = {
        "type": "set_object",
        "path": "/meshcat/x",
        "object": {"object": {"type": "_meshfile_object", "format": "dae",
                              "data": "<a></script><b>", "resources": {}}},
    }  # fmt: skip
    packed = base64.b64encode(umsgpack.packb(command)).decode()
    page = (
        "<script>\nvar viewer = new MeshCat.Viewer(document.body);\n"
        f'fetch("data:application/octet-binary;base64,{packed}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
        "</script>"
    )
    shared = share_meshes(page)
    assert shared.count("</script>") == 2  # the helper's and the page's own
    assert scene_commands(shared) == [command]


def test_write_html_replay_shares_meshes(tmp_path: Path) -> None:
    run = synthetic_run(duration=1.0, period=0.01, urdf=ASR)
    size = play.write_html_replay(run, tmp_path / "asr.html")
    page = (tmp_path / "asr.html").read_text()
    assert size == len(page.encode()) and "var fttpnnMeshes = " in page
