"""Progress bars shared by the recording commands."""

from tqdm import tqdm


def episode_bar(total: int, quiet: bool):
    """A progress bar over kept episodes, and the callback `progress(seed, kept)` that moves it."""
    bar = tqdm(total=total, unit="episode", disable=quiet)
    discarded = [0]

    def progress(seed, ok):
        bar.update(1 if ok else 0)
        discarded[0] += 0 if ok else 1
        bar.set_postfix_str(f"seed {seed}, discarded {discarded[0]}")

    return bar, progress
