"""A kick animation as one self-contained HTML page: no server, no network.

meshcat-python's ``static_html()`` asks a running server for the scene. Here the page is built
directly: meshcat's viewer bundle (``meshcat/viewer/dist/main.min.js`` from the wheel) inlined,
then the scene commands msgpack-encoded exactly as the server would send them over its
websocket, base64 in a JSON array, fed to ``viewer.handle_command_bytearray`` on load.

A small probe (``window.kickocp``) lets tests and users seek the animation: opening the page
as ``kick.html#seek=T`` pauses it at wall time ``T`` (``#seek=end``: the end of the kick) and
writes the positions of the joints (in the result's world frame) into ``<pre id="kickocp-probe">`` as JSON.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import umsgpack

from ._files import write_bytes
from .scene import ROOT

PROBE_ID = "kickocp-probe"
_COMMANDS_ID = "kickocp-commands"


def viewer_bundle() -> str:
    import meshcat

    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


def encode_commands(commands: list[dict]) -> list[str]:
    return [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in commands]


_PROBE_JS = """
(function () {
  var parts = ["hip", "knee", "foot"];
  var root = %(root)s;
  function worldPosition(name) {
    var node = viewer.scene_tree.find(root.concat([name]));
    var v = new MeshCat.THREE.Vector3();
    viewer.scene.updateMatrixWorld(true);
    node.object.getWorldPosition(v);
    // Back to the result's frame (e3 up, hip at the origin): undo meshcat's y-up scene
    // rotation and the shift of the kick's root that centres the view.
    viewer.scene_tree.find(root).object.worldToLocal(v);
    return [v.x, v.y, v.z];
  }
  function seek(time) {
    viewer.animator.pause();
    viewer.animator.seek(time);
    viewer.animator.display_progress(time);
    var probe = {time: time, duration: viewer.animator.duration};
    parts.forEach(function (p) { probe[p] = worldPosition(p); });
    var trail = viewer.scene_tree.find(root.concat(["trail"])).children;
    probe.trail_visible = Object.keys(trail).filter(function (k) { return trail[k].object.visible; }).length;
    document.getElementById("%(probe)s").textContent = JSON.stringify(probe);
    return probe;
  }
  window.kickocp = {seek: seek, worldPosition: worldPosition, meta: %(meta)s};
  var m = /seek=([^&]+)/.exec(window.location.hash);
  if (m) { seek(m[1] === "end" ? %(kick_end)r : parseFloat(m[1])); }
})();
"""

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>%(title)s</title>
<style>
body { margin: 0; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#kickocp-caption { position: absolute; left: 10px; top: 8px; font: 14px sans-serif; color: #222;
  background: rgba(255,255,255,0.7); padding: 2px 6px; }
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="kickocp-caption">%(caption)s</div>
<pre id="%(probe)s" style="display:none"></pre>
<script type="application/json" id="%(commands_id)s">%(commands)s</script>
<script>%(bundle)s</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
JSON.parse(document.getElementById("%(commands_id)s").textContent).forEach(function (b64) {
  viewer.handle_command_bytearray(Uint8Array.from(atob(b64), function (c) { return c.charCodeAt(0); }));
});
%(probe_js)s
</script>
</body>
</html>
"""


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def page(commands: list[dict], title: str, caption: str, meta: dict) -> str:
    """The HTML text. ``meta['kick_end']`` is the wall time of the last pose of the kick."""
    root = [p for p in ROOT.split("/") if p]
    probe_js = _PROBE_JS % {"root": json.dumps(root), "probe": PROBE_ID, "meta": json.dumps(meta),
                            "kick_end": float(meta["kick_end"])}
    return _PAGE % {
        "title": _escape(title), "caption": _escape(caption), "probe": PROBE_ID,
        "commands_id": _COMMANDS_ID, "commands": json.dumps(encode_commands(commands)),
        # An inline script ends at the first "</script"; the bundle has none, guard anyway.
        "bundle": viewer_bundle().replace("</script", "<\\/script"), "probe_js": probe_js,
    }


def write_html(path, commands: list[dict], title: str, caption: str, meta: dict) -> Path:
    path = Path(path)
    return write_bytes(path, page(commands, title, caption, meta).encode("utf-8"))


def read_commands(path) -> list[dict]:
    """Decode the commands embedded in a page written by :func:`write_html`."""
    text = Path(path).read_text(encoding="utf-8")
    match = re.search(rf'<script type="application/json" id="{_COMMANDS_ID}">(.*?)</script>', text, re.S)
    if match is None:
        raise ValueError(f"{path}: no kickocp command block")
    return [umsgpack.unpackb(base64.b64decode(s)) for s in json.loads(match.group(1))]
