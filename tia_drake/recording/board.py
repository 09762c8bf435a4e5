"""`tia board`: the task frame's ChArUco board (scene_data BOARD) to print at true scale.

The board is 480 x 360 mm, more than an A4 or Letter sheet holds, so a PDF on a smaller paper splits it into
tiles cut along square edges: the user trims each sheet at its dashed line and butts the sheets square to square.
Every sheet names its tile and the square size, and carries a 100 mm bar to check the print scale with a
ruler (printers "fit to page" unless told not to). The squares and markers are OpenCV's own image of the board
(CharucoBoard.generateImage), placed at exactly BOARD["square"] per square, so the detector that defines the
task frame reads what was printed. A PNG is the whole board at `dpi` with that resolution in its header.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from fpdf import FPDF
from PIL import Image

from tia_drake.errors import TiaError
from tia_drake.files import write_atomic
from tia_drake.perception.task_frame import charuco_board
from tia_drake.scene_data import BOARD

PAPERS_MM = {"a4": (210.0, 297.0), "letter": (215.9, 279.4), "a3": (297.0, 420.0), "a2": (420.0, 594.0),
             "tabloid": (279.4, 431.8)}
MARGIN_MM = 12.0  # printers leave 4-6 mm blank; the text and bar sit in the rest
PX_PER_SQUARE = 720  # the raster placed in the PDF: 12 px per mm at 60 mm squares, finer than any printer's dot


class BoardError(TiaError, ValueError):
    """A board request that cannot be met (an unknown paper or format)."""


@dataclass(frozen=True)
class Tile:
    columns: range  # the board's squares this sheet holds
    rows: range
    landscape: bool


def board_image(px_per_square: int) -> np.ndarray:
    """uint8 [rows * px, cols * px]: OpenCV's image of the board, no margin, one marker border bit."""
    cols, rows = BOARD["squares"]
    return charuco_board().generateImage((cols * px_per_square, rows * px_per_square), marginSize=0, borderBits=1)


def tiles(paper: str) -> list[Tile]:
    """The fewest sheets of `paper` (portrait or landscape, whichever needs fewer) that hold the board in whole
    squares, the squares shared out as evenly as the sheets allow."""
    if paper not in PAPERS_MM:
        raise BoardError(f"--paper {paper}: unknown paper; expected one of {', '.join(PAPERS_MM)}")
    cols, rows = BOARD["squares"]
    side = 1000.0 * BOARD["square"]
    best = None
    for landscape in (False, True):
        w, h = PAPERS_MM[paper][::-1] if landscape else PAPERS_MM[paper]
        across, down = int((w - 2 * MARGIN_MM) // side), int((h - 2 * MARGIN_MM - 14.0) // side)  # 14 mm of text
        if across < 1 or down < 1:
            continue
        nx, ny = math.ceil(cols / across), math.ceil(rows / down)
        if best is None or nx * ny < best[0] * best[1]:
            best = (nx, ny, landscape)
    if best is None:
        raise BoardError(f"--paper {paper}: a {side:.0f} mm square does not fit on it")
    nx, ny, landscape = best
    return [Tile(c, r, landscape) for r in _split(rows, ny) for c in _split(cols, nx)]


def _split(n: int, k: int) -> list[range]:
    """0..n-1 in k runs as even as whole numbers allow."""
    return [range(i * n // k, (i + 1) * n // k) for i in range(k)]


def write_board(out: Path, paper: str = "a4", dpi: int = 300) -> int:
    """Writes the board to `out` (.pdf on `paper`, or .png at `dpi`); returns the number of sheets."""
    out = Path(out)
    kind = out.suffix.lower()
    if kind == ".pdf":
        data, sheets = _pdf(paper)
    elif kind == ".png":
        data, sheets = _png(dpi), 1
    else:
        raise BoardError(f"--out {out}: expected a .pdf or .png file name")
    write_atomic(out, data)
    return sheets


def _label() -> str:
    cols, rows = BOARD["squares"]
    return (f"tia_drake task-frame board: ChArUco {cols}x{rows} {BOARD['dictionary']}, "
            f"square {1000 * BOARD['square']:.1f} mm, marker {1000 * BOARD['marker']:.1f} mm")


def _pdf(paper: str) -> tuple[bytes, int]:
    layout = tiles(paper)
    side = 1000.0 * BOARD["square"]
    image = board_image(PX_PER_SQUARE)
    pdf = FPDF(unit="mm", format=PAPERS_MM[paper])
    pdf.set_auto_page_break(False)
    pdf.set_creator("tia board")
    for k, tile in enumerate(layout):
        pdf.add_page(orientation="L" if tile.landscape else "P")
        x0, y0 = MARGIN_MM, MARGIN_MM + 14.0
        part = image[tile.rows.start * PX_PER_SQUARE:tile.rows.stop * PX_PER_SQUARE,
                     tile.columns.start * PX_PER_SQUARE:tile.columns.stop * PX_PER_SQUARE]
        png = io.BytesIO()
        Image.fromarray(part).save(png, format="PNG", optimize=True)
        pdf.image(png, x=x0, y=y0, w=len(tile.columns) * side, h=len(tile.rows) * side)
        pdf.set_draw_color(0)
        pdf.set_dash_pattern(dash=2, gap=2)  # the cut line: the tile's own edge, where it meets its neighbour
        pdf.rect(x0, y0, len(tile.columns) * side, len(tile.rows) * side)
        pdf.set_dash_pattern()
        pdf.set_font("helvetica", size=8)
        pdf.set_xy(x0, MARGIN_MM - 4.0)
        pdf.cell(text=_label())
        pdf.set_xy(x0, MARGIN_MM)
        pdf.cell(text=f"sheet {k + 1} of {len(layout)}: columns {tile.columns.start + 1}-{tile.columns.stop}, "
                      f"rows {tile.rows.start + 1}-{tile.rows.stop}; print at 100 % (no fit to page), trim at the "
                      f"dashed line; the bar below is 100 mm")
        pdf.set_line_width(0.5)
        pdf.line(x0, MARGIN_MM + 8.0, x0 + 100.0, MARGIN_MM + 8.0)
        for tick in (0.0, 50.0, 100.0):
            pdf.line(x0 + tick, MARGIN_MM + 6.0, x0 + tick, MARGIN_MM + 10.0)
        pdf.set_line_width(0.2)
    return bytes(pdf.output()), len(layout)


def _png(dpi: int) -> bytes:
    if not 72 <= dpi <= 1200:
        raise BoardError(f"--dpi {dpi}: expected 72 to 1200 dots per inch")
    px = round(1000.0 * BOARD["square"] / 25.4 * dpi)  # per square, to the nearest dot
    board = board_image(px)
    margin = round(15.0 / 25.4 * dpi)
    page = np.full((board.shape[0] + 2 * margin, board.shape[1] + 2 * margin), 255, np.uint8)
    page[margin:-margin, margin:-margin] = board
    scale = dpi / 300.0
    text = f"{_label()}; at {dpi} dpi ({px} dots per square: {px / dpi * 25.4:.2f} mm)"
    cv2.putText(page, text, (margin, int(margin * 0.6)), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, 0,
                max(1, round(scale)), cv2.LINE_AA)
    png = io.BytesIO()
    Image.fromarray(page).save(png, format="PNG", dpi=(dpi, dpi), optimize=True)
    return png.getvalue()
