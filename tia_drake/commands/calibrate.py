"""`tia calibrate`: intrinsics and distortion of one camera, into cameras.json."""

from pathlib import Path

from tia_drake.recording.calibrate import calibrate, write_cameras


def run(args) -> int:
    result = calibrate(args.inputs, args.model, args.min_views)
    write_cameras(Path(args.out), args.name, result)
    K = result.K
    print(f"{args.name}: {result.width}x{result.height}, fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} px, principal point "
          f"({K[0, 2]:.2f}, {K[1, 2]:.2f}), distortion {[round(float(d), 5) for d in result.distortion]}")
    print(f"RMS reprojection error {result.rms_px:.3f} px over {result.views} distinct views of {result.frames} "
          f"frames; wrote {args.out}")
    return 0
