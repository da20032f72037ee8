"""The static replay page with each mesh file embedded once.

meshcat's ``static_html`` writes every scene command as base64 msgpack, one mesh file per
geometry object: an arm whose links reuse a Collada file (example-robot-data's ASR arm uses
one three times) carries it three times, and base64 adds a third to each copy. :func:`share_meshes`
rewrites the page so that each distinct mesh file appears once, as JSON text in a
``fttpnnMeshes`` table, and the commands that use it are replayed from JSON through the
viewer's own ``handle_command``, each still behind a ``fetch`` of its own like the commands
around it, so they run in the order meshcat wrote them. A page without mesh files is
returned unchanged.
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
from typing import Any

import umsgpack

__all__ = ["COMMAND", "MESH_CALL", "mesh_key", "share_meshes"]

COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
"""One scene command of meshcat's static page (the base64 is its msgpack)."""
MESH_CALL = re.compile(r'fttpnnCommand\((\{.*\}), "([0-9a-f]{64})"\)\);$', re.MULTILINE)
"""One command rewritten by :func:`share_meshes`: its JSON (mesh data taken out) and key."""

_VIEWER = "var viewer = new MeshCat.Viewer("
_HELPER = """<script>
var fttpnnMeshes = %s;
function fttpnnCommand(command, key) {
    var mesh = fttpnnMeshes[key];
    command.object.object.data = mesh.data;
    command.object.object.resources = mesh.resources;
    viewer.handle_command(command);
}
</script>
"""


def _mesh(command: dict[str, Any]) -> dict[str, Any] | None:
    """The mesh-file object of a ``set_object`` command, or None."""
    if command.get("type") != "set_object":
        return None
    inner = (command.get("object") or {}).get("object") or {}
    return inner if inner.get("type") == "_meshfile_object" else None


def mesh_key(mesh: dict[str, Any]) -> str:
    """The key of a mesh file's content: sha256 of its format, data and resources."""
    text = json.dumps([mesh.get("format"), mesh.get("data"), mesh.get("resources")])
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _script_json(value: Any) -> str:
    # JSON inside <script>: "</" would end the element, so it is written "<\/" (valid JSON)
    return json.dumps(value, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")


def share_meshes(page: str) -> str:
    """``page`` with each mesh file embedded once (see the module docstring)."""
    meshes: dict[str, dict[str, Any]] = {}

    def rewrite(match: re.Match[str]) -> str:
        command = umsgpack.unpackb(base64.b64decode(match.group(1)))
        mesh = _mesh(command)
        if mesh is None:
            return match.group(0)
        key = mesh_key(mesh)
        meshes.setdefault(key, {"data": mesh["data"], "resources": mesh.get("resources") or {}})
        mesh["data"], mesh["resources"] = "", {}
        return f'fetch("data:,").then(() => fttpnnCommand({_script_json(command)}, "{key}"));\n'

    rewritten = COMMAND.sub(rewrite, page)
    if not meshes:
        return page
    at = rewritten.rindex("<script>", 0, rewritten.index(_VIEWER))
    return rewritten[:at] + _HELPER % _script_json(meshes) + rewritten[at:]
