"""Screenshots of the 3D replay for docs/replay.md: the Fig. 6 rollover (before the turn,
two wheels lifting, the rollover) and the Fig. 6 closed loop, in which the controller
holds the vehicle.

Usage, from the repository root (needs Chromium, as the replay's browser test)::

    .venv/bin/python docs/img/make_replay_images.py   # writes docs/img/replay_*.png
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from atvsim.replay import ReplayPage, load_run, write_html  # noqa: E402
from atvsim.scenario import load_scenario, run_scenario  # noqa: E402

#: (scenario, [(time [s], image name)])
SHOTS = [
    (
        "scenarios/paper/fig06_rollover_high_grip.toml",
        [(8.0, "replay_fig06_before_turn.png"), (14.45, "replay_fig06_lifting.png"),
         (14.59, "replay_fig06_rollover.png")],
    ),
    ("scenarios/control/fig06_closed_loop.toml", [(14.6, "replay_closed_loop.png")]),
]  # fmt: skip


def main() -> int:
    import dataclasses

    with tempfile.TemporaryDirectory(prefix="atvsim-replay-docs-") as tmp:
        for k, (path, shots) in enumerate(SHOTS):
            scenario = load_scenario(ROOT / path)
            scenario = dataclasses.replace(scenario, outputs=dataclasses.replace(scenario.outputs, pose=True))
            out = Path(tmp) / str(k)
            run_scenario(scenario, out, progress=False)
            html = write_html(load_run(out))
            with ReplayPage(html, size=(900, 600)) as page:
                for t, name in shots:
                    png = out / name
                    png.write_bytes(page.png(t))
                    shutil.copy(png, ROOT / "docs" / "img" / name)
                    print(f"wrote docs/img/{name} (t = {t} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
