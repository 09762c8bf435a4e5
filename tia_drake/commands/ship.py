"""`tia ship`: a `tia pipeline` run's policy as a folder to commit (the weights, float16 with --half, the recipe,
the normaliser and the deployment scenario the policy was evaluated in), so that
`tia evaluate FOLDER/scenario.yaml --policy FOLDER` runs it on a fresh clone without training."""

import json
from pathlib import Path

from tia_drake.files import write_atomic
from tia_drake.policy.checkpoint import CheckpointError, load_policy, save_checkpoint

# provenance kept from the run's normalizer.json; the rest (the run's own paths) means nothing in another clone
KEPT = ("step", "train_episodes", "val_episodes")


def run(args) -> int:
    run_dir, out = Path(args.run), Path(args.out)
    checkpoint, scenario = run_dir / "train" / "checkpoint", run_dir / "scenario.yaml"
    marker = run_dir / "train" / "pipeline.json"
    for needed, what in ((scenario, "the deployment scenario of an evaluated run"), (marker, "the training's record")):
        if not needed.is_file():
            raise CheckpointError(f"{needed}: not found (expected {what}, in a folder `tia pipeline` trained and "
                                  "evaluated)")
    model = load_policy(checkpoint)
    earlier = json.loads((checkpoint / "normalizer.json").read_text())
    provenance = {k: earlier[k] for k in KEPT if k in earlier}
    provenance["dataset_sha256"] = json.loads(marker.read_text()).get("dataset_sha256")
    save_checkpoint(out, model, provenance, half=args.half)
    write_atomic(out / "scenario.yaml", scenario.read_text())
    print(f"wrote {out}: model.safetensors ({'float16' if args.half else 'float32'}), config.json, normalizer.json, "
          f"scenario.yaml")
    return 0
