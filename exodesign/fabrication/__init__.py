"""The printable kit: chain elements, pins, mounts, print rules, plate, bill of materials (mm in files).

One module per concern: ``chain`` (the elements of eq. 1; their parameters in ``geometry``), ``pins``,
``mounts`` (calf mount, thigh mount, end cap), ``print_profile`` (the FDM rules), ``printability`` (print pose,
overhang, walls, clearances on the meshes), ``assembly`` (poses over the knee motion, interference sweep), ``plate``,
``bom``, ``strength`` (the joints under the peak tendon force) and ``kit`` (build, check and write a design's
kit).
"""

from .assembly import SWEEP_DEG, SweepResult, interference_sweep, pose_kit
from .bom import BomItem, bill_of_materials, bom_csv
from .chain import (
    ASSEMBLY_NAME,
    HALF_SUFFIXES,
    N_ELEMENTS_MAX,
    ChainGeometry,
    ChainSolids,
    build_chain,
    check_n_elements,
    curve_frame,
    joint_arc_lengths,
    locking_angles,
    inner_link,
    min_elements,
    split_element,
    to_frame,
)
from .kit import (
    KIT_FILE_PATTERNS,
    Kit,
    KitReport,
    build_kit,
    check_kit,
    chord_frame_meshes,
    export_kit,
    kit_bom,
    kit_file_names,
    motion_parts,
)
from .mounts import MountGeometry, calf_mount, end_cap, thigh_mount, thigh_mount_standoff_m
from .part_checks import check_part, check_posed_arrays, pose_part, posed_arrays
from .pins import pin_length_mm, pin_solids
from .plate import PlateLayout, layout_plate, plate_3mf
from .print_profile import PrintProfile
from .printability import flat_faces, gap, mesh_ok, overhang, print_pose, to_trimesh, verify_bridges, wall_thickness
from .strength import joint_loads, joint_strength, peak_tendon_force_N

__all__ = [
    "ChainGeometry", "ChainSolids", "build_chain", "check_n_elements", "min_elements", "curve_frame",
    "joint_arc_lengths", "locking_angles", "to_frame", "ASSEMBLY_NAME", "N_ELEMENTS_MAX",
    "PrintProfile", "MountGeometry", "calf_mount", "thigh_mount", "end_cap", "pin_solids", "pin_length_mm",
    "to_trimesh", "print_pose", "flat_faces", "overhang", "wall_thickness", "gap", "mesh_ok",
    "pose_kit", "interference_sweep", "SweepResult", "SWEEP_DEG",
    "PlateLayout", "layout_plate", "plate_3mf", "BomItem", "bill_of_materials", "bom_csv",
    "Kit", "KitReport", "build_kit", "check_kit", "export_kit", "kit_bom", "kit_file_names", "chord_frame_meshes",
    "KIT_FILE_PATTERNS", "thigh_mount_standoff_m",
    "joint_loads", "joint_strength", "peak_tendon_force_N",
    "verify_bridges",
    "check_part", "posed_arrays", "check_posed_arrays",
    "HALF_SUFFIXES", "inner_link", "split_element", "motion_parts", "pose_part",
]
