"""`tia board`: the printed board is the task frame's board, at true scale."""

import cv2
import numpy as np
import pypdfium2 as pdfium
import pytest

from tia_drake.cli import main
from tia_drake.perception.task_frame import _detector
from tia_drake.recording.board import MARGIN_MM, BoardError, tiles, write_board
from tia_drake.scene_data import BOARD

DPI = 200


def _square_mm(grey: np.ndarray, dpi: float) -> tuple[int, float]:
    """(corners found, the median distance between neighbouring chessboard corners in mm)."""
    corners, ids, _, _ = _detector().detectBoard(grey)
    if ids is None:
        return 0, float("nan")
    inner = BOARD["squares"][0] - 1
    at = dict(zip(ids.ravel().tolist(), corners.reshape(-1, 2)))
    steps = [np.linalg.norm(at[i] - at[i + 1]) for i in at if i + 1 in at and i % inner != inner - 1]
    steps += [np.linalg.norm(at[i] - at[i + inner]) for i in at if i + inner in at]
    return len(at), float(np.median(steps)) / dpi * 25.4


def test_a_one_sheet_a2_print_reads_back_at_true_scale(tmp_path):
    out = tmp_path / "board.pdf"
    assert write_board(out, "a2") == 1
    page = pdfium.PdfDocument(str(out))[0]
    grey = cv2.cvtColor(page.render(scale=DPI / 72).to_numpy()[..., :3], cv2.COLOR_RGB2GRAY)
    found, square = _square_mm(grey, DPI)
    assert found == (BOARD["squares"][0] - 1) * (BOARD["squares"][1] - 1)
    assert abs(square - 1000 * BOARD["square"]) < 0.15


def test_a4_sheets_trimmed_and_butted_make_the_whole_board(tmp_path):
    """Each sheet's tile cut out at its dashed line and laid at its squares' place: all corners, true scale."""
    out = tmp_path / "board.pdf"
    layout = tiles("a4")
    assert write_board(out, "a4") == len(layout) > 1
    px = 1000 * BOARD["square"] / 25.4 * DPI
    cols, rows = BOARD["squares"]
    whole = np.full((round(rows * px) + 80, round(cols * px) + 80), 255, np.uint8)
    for page, tile in zip(pdfium.PdfDocument(str(out)), layout):
        grey = cv2.cvtColor(page.render(scale=DPI / 72).to_numpy()[..., :3], cv2.COLOR_RGB2GRAY)
        x0, y0 = round(MARGIN_MM / 25.4 * DPI), round((MARGIN_MM + 14.0) / 25.4 * DPI)
        w, h = round(len(tile.columns) * px), round(len(tile.rows) * px)
        X, Y = 40 + round(tile.columns.start * px), 40 + round(tile.rows.start * px)
        whole[Y + 2:Y + h - 2, X + 2:X + w - 2] = grey[y0 + 2:y0 + h - 2, x0 + 2:x0 + w - 2]  # inside the cut line
    found, square = _square_mm(whole, DPI)
    assert found == (cols - 1) * (rows - 1)
    assert abs(square - 1000 * BOARD["square"]) < 0.15


def test_png_carries_its_resolution(tmp_path):
    from PIL import Image

    out = tmp_path / "board.png"
    write_board(out, dpi=150)
    image = Image.open(out)
    assert image.info["dpi"] == pytest.approx((150, 150), abs=0.05)  # stored in dots per metre
    found, square = _square_mm(np.asarray(image.convert("L")), 150)
    assert found == 35 and abs(square - 60.0) < 0.2


def test_bad_requests_are_one_line(tmp_path, capsys):
    with pytest.raises(BoardError, match="--paper b5: unknown paper"):
        tiles("b5")
    assert main(["board", "--out", str(tmp_path / "board.svg")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "expected a .pdf or .png" in err
    assert not (tmp_path / "board.svg").exists()
