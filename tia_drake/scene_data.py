"""Dimensions of the generated scene objects, shared by the model generator
(models/scenes/make_scenes.py writes the SDFs from them) and the tasks (which plan and judge
with them). Plain numbers, metres and kilograms; no simulator imports.
"""

# Pan flipping: the foods (frame at the centre of the underside, +z up).
FOODS = dict(egg=dict(radius=0.042, white=0.006, yolk=(0.015, 0.006), mass=0.05, mu=0.15),
             burger_bun=dict(radius=0.042, height=0.03, mass=0.035, mu=0.35),
             patty=dict(radius=0.04, height=0.012, mass=0.11, mu=0.25))


def food_height(name: str) -> float:
    f = FOODS[name]
    return f["white"] + f["yolk"][1] if "white" in f else f["height"]


# Wine-bottle balancing. The bottle's frame is at the centre of its base, +z along its axis to
# the mouth; the rack's on the table under the board's centre, +y the way the neck goes in.
WINE = dict(body_radius=0.037, body_length=0.20, shoulder_length=0.05, neck_radius=0.015, neck_length=0.085,
            mass=1.25, com_z=0.105,  # full: the wine's weight sits low in the body
            hole_half=0.019, hole_height=0.15,  # square hole in the board, centre above the table
            board=(0.12, 0.05, 0.21),  # width (x), thickness (y), top above the table
            foot=(0.14, 0.13, 0.06, 0.015),  # width, reach under the bottle (-y), reach behind (+y), thickness
            pad_radius=0.004,  # rubber pads under the foot's corners
            rest_axis_height=0.08,  # the bottle's axis above the table on its rest
            screw_radius=0.005)


# The ChArUco board that defines the task frame in human demonstrations (printed on card, lying
# on the table on the person's side of the work area, where no task object covers it). OpenCV's
# board frame has x along its rows of squares, y down the printed image and z into the card; the
# board lies face up, its top-left corner at `top_left` (task x, y; the print `height` above the
# table), its x along the task's x and its y along the task's -y.
BOARD = dict(dictionary="DICT_4X4_50", squares=(8, 6), square=0.06, marker=0.038,
             top_left=(-0.64, 0.18), height=0.0012, texture_px_per_square=160)


def board_corners() -> list[tuple[float, float, float]]:
    """The board print's outer corners in the task frame: top-left, top-right, bottom-right, bottom-left."""
    (x0, y0), z = BOARD["top_left"], BOARD["height"]
    w, h = BOARD["squares"][0] * BOARD["square"], BOARD["squares"][1] * BOARD["square"]
    return [(x0, y0, z), (x0 + w, y0, z), (x0 + w, y0 - h, z), (x0, y0 - h, z)]
