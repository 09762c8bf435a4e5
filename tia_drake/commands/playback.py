"""`tia playback`: serve a recorded playback.html on 127.0.0.1 and print its URL."""

import http.server
from functools import partial
from pathlib import Path

from tia_drake.errors import TiaError

_MARKER = b"<title>Drake MeshCat</title>"  # in the head of every page Meshcat.StaticHtml() writes


def check_playback(path: Path) -> None:
    """Raises TiaError unless `path` is a playback page that `tia simulate` (Drake's Meshcat) wrote."""
    if not path.is_file():
        raise TiaError(f"{path}: file not found (expected a playback.html written by `tia simulate`)")
    try:
        with path.open("rb") as f:
            head = f.read(4096)
    except OSError as e:
        raise TiaError(f"{path}: cannot read it ({e.strerror})") from None
    if _MARKER not in head:
        raise TiaError(f"{path}: not a playback (expected a playback.html written by `tia simulate`)")


def run(args) -> int:
    path = Path(args.file)
    check_playback(path)
    handler = partial(http.server.SimpleHTTPRequestHandler, directory=str(path.parent.resolve()))
    handler.log_message = lambda *a, **k: None
    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", args.port), handler)
    except OSError as e:
        raise TiaError(f"--port {args.port}: cannot serve on 127.0.0.1 ({e.strerror})") from None
    url = f"http://127.0.0.1:{server.server_address[1]}/{path.name}"
    print(f"serving {path} at {url}  (Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
