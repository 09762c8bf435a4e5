"""`tia board`: the task frame's ChArUco board, to print."""

from pathlib import Path

from tia_drake.recording.board import write_board
from tia_drake.scene_data import BOARD


def run(args) -> int:
    sheets = write_board(Path(args.out), args.paper, args.dpi)
    where = f"{sheets} {args.paper} sheet(s)" if Path(args.out).suffix.lower() == ".pdf" else f"{args.dpi} dpi"
    print(f"wrote {args.out}: the {BOARD['squares'][0]}x{BOARD['squares'][1]} board, {1000 * BOARD['square']:.0f} mm "
          f"squares, on {where}; print at 100 % and check the 100 mm bar with a ruler")
    return 0
