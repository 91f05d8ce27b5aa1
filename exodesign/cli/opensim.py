"""``exodesign opensim``: the design's tendon as an OpenSim actuator, on the user's model or a minimal leg."""

from __future__ import annotations

__all__ = ["register", "cmd_opensim"]


def cmd_opensim(args) -> int:
    """Write an .osim with the design's tendon (PathActuator on a FunctionBasedPath of the knee) and check it."""
    from pathlib import Path

    from ..checks import InputError
    from ..design import load_design
    from ..interop.opensim import export_opensim
    from ..outputs import OutputSet, preflight, staged

    out = Path(args.out)
    if out.suffix.lower() != ".osim":  # checked on the user's path, before staging renames it
        raise InputError(f"--out {out} must end in .osim")
    outputs = OutputSet(files=[out])
    preflight(outputs, force=args.force)
    design = load_design(args.design)
    sign = {None: None, "positive": 1, "negative": -1}[args.flexion]
    with staged(outputs, force=args.force) as st:
        res = export_opensim(design, st.file(out), model=args.model, coordinate=args.coordinate, thigh=args.thigh,
                             shank=args.shank, flexion_sign=sign)
    print(f"design: {design.name}   model: {args.model or 'minimal planar leg (de Leva)'}   out: {out}")
    print(res.summary())
    print(f"wrote {out} ({res.seconds:.1f} s, OpenSim {res.opensim_version})")
    return 0


def register(sub) -> None:
    """Add ``opensim`` to the sub-command parsers ``sub``."""
    x = sub.add_parser("opensim", help="write an OpenSim model with the design's tendon as a PathActuator",
                       description="Add the design's tendon to an OpenSim model as a PathActuator on a "
                                   "FunctionBasedPath of the knee coordinate (exact length and moment arm), "
                                   "optimal force = the 400 N actuator limit. Without --model: a minimal planar "
                                   "leg (thigh, shank, foot; de Leva masses of the design's subject). Needs the "
                                   "optional opensim package: pip install -e '.[opensim]'.")
    x.add_argument("design", help="design JSON")
    x.add_argument("--out", required=True, help="the .osim to write")
    x.add_argument("--model", help="an OpenSim model (.osim) to add the actuator to (default: a minimal planar leg)")
    x.add_argument("--coordinate", default="knee_angle_r", help="the knee coordinate (default knee_angle_r)")
    x.add_argument("--thigh", default="femur_r", help="the thigh body (default femur_r)")
    x.add_argument("--shank", default="tibia_r", help="the shank body (default tibia_r)")
    x.add_argument("--flexion", choices=("positive", "negative"),
                   help="assert the coordinate's sign in flexion (default: detected from the model)")
    x.add_argument("--force", action="store_true", help="overwrite --out")
    x.set_defaults(func=cmd_opensim)
