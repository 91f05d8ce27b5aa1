"""The README's figure: the chain fitted for 1.89 m on that person's leg at four knee angles (Fig. 2).

    python docs/make_figures.py [--out docs/device.png]

Sizes the design as ``exodesign fit --height 1.89`` does (BMI 25 mass, the default posture envelope),
then draws it with :func:`exodesign.plots.plot_device_poses` on the person's knee tissue, in mm.
"""

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import exodesign as ex  # noqa: E402
from exodesign.design import default_mass_kg  # noqa: E402
from exodesign.plots import plot_device_poses  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "device.png"))
    args = ap.parse_args()
    person = ex.Subject(1.89, default_mass_kg(1.89), "M")
    res = ex.optimize_design(person)
    angles = [math.radians(a) for a in (0, 60, 100, 145)]
    fig, axes = plt.subplots(1, 4, figsize=(16, 7.0))
    handles, labels = plot_device_poses(res.tissue, res.profile, res.attachment, angles, axes)
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 7), fontsize=9)
    fig.suptitle(f"exodesign fit --height 1.89: the chain on the leg ({person.height_m:.2f} m, "
                 f"{person.mass_kg:.0f} kg), knee frame [mm]")
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
