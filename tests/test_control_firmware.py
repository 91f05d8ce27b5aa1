"""Firmware tables: a C program compiled against the generated header interpolates what Python does."""

import json
import math
import shutil
import subprocess

import numpy as np
import pytest

import exodesign as ex
from exodesign.control.firmware import FORMATS, design_hash, firmware_tables, interp_uniform, write_tables

CC = shutil.which("cc") or shutil.which("gcc")


@pytest.fixture(scope="module")
def tables(reference_design):
    return firmware_tables(reference_design)


def test_tables_are_the_geometry_and_the_belt(tables, reference_design):
    """Nodes: the exact moment arm; between nodes within linear-interpolation error; belt tables invert each other."""
    d = reference_design
    nodes = np.radians(np.arange(0.0, 145.0 + 1e-9, 0.5))
    np.testing.assert_array_equal(tables.moment_arm_m, ex.moment_arm(d.profile, d.attachment, nodes))
    mid = np.arange(0.25, 145.0, 0.5)
    exact = ex.moment_arm(d.profile, d.attachment, np.radians(mid))
    assert max(abs(tables.moment_arm(m) - e) for m, e in zip(mid, exact)) < 2e-5
    el = ex.type1_belt()
    y = np.arange(tables.belt_force_N.size) * tables.belt_dy
    np.testing.assert_allclose(np.polyval(el.elongation_poly_N, tables.belt_force_N), y, atol=1e-12)
    assert tables.limits["force_limit_N"] == pytest.approx(el.force_max_N)
    assert tables.design_hash == design_hash(d) and len(tables.design_hash) == 64
    other = d.replace(name="other")
    assert design_hash(other) != tables.design_hash


def test_interp_uniform_by_hand():
    t = [0.0, 10.0, 40.0]
    assert interp_uniform(t, 1.0, 2.0, 2.0) == 5.0
    assert interp_uniform(t, 1.0, 2.0, 4.0) == 25.0
    assert interp_uniform(t, 1.0, 2.0, -3.0) == 0.0 and interp_uniform(t, 1.0, 2.0, 9.0) == 40.0


C_MAIN = r"""
#include <stdio.h>
#include "exo_tables.h"
int main(void) {
    double x;
    while (scanf("%lf", &x) == 1) {
        printf("%.17g %.17g %.17g %.17g %.17g\n",
               exo_interp(EXO_MOMENT_ARM_M, EXO_N_THETA, EXO_THETA0_DEG, EXO_DTHETA_DEG, x),
               exo_interp(EXO_PATH_M, EXO_N_THETA, EXO_THETA0_DEG, EXO_DTHETA_DEG, x),
               exo_interp(EXO_WRAP_RAD, EXO_N_THETA, EXO_THETA0_DEG, EXO_DTHETA_DEG, x),
               exo_interp(EXO_BELT_FORCE_N, EXO_N_BELT, 0.0, EXO_BELT_DY, x / 72.5),
               exo_interp(EXO_BELT_ELONGATION, EXO_N_BELT, 0.0, EXO_BELT_DF_N, x * 2.3));
    }
    printf("%d %s %.17g\n", EXO_TABLES_VERSION, EXO_DESIGN_SHA256, EXO_FORCE_LIMIT_N);
    return 0;
}
"""


@pytest.mark.skipif(CC is None, reason="no system C compiler")
def test_c_program_interpolates_as_python(tables, tmp_path, rng):
    write_tables(tables, tmp_path, "c")
    (tmp_path / "main.c").write_text(C_MAIN)
    exe = tmp_path / "main"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c")],
                   check=True, cwd=tmp_path, capture_output=True)
    x = np.concatenate([rng.uniform(-5.0, 150.0, 400), np.arange(0.0, 145.1, 0.5)])  # off and on the nodes
    res = subprocess.run([str(exe)], input="\n".join(repr(float(v)) for v in x), capture_output=True, text=True,
                         check=True).stdout.splitlines()
    got = np.array([[float(v) for v in line.split()] for line in res[:-1]])
    t = tables
    want = np.array([[interp_uniform(t.moment_arm_m, 0.0, 0.5, v), interp_uniform(t.path_m, 0.0, 0.5, v),
                      interp_uniform(t.wrap_rad, 0.0, 0.5, v), interp_uniform(t.belt_force_N, 0.0, t.belt_dy, v / 72.5),
                      interp_uniform(t.belt_elongation, 0.0, t.belt_df_N, v * 2.3)] for v in x])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # and against an independent interpolation of the geometry (numpy's, on the exact node values)
    nodes = np.arange(0.0, 145.0 + 1e-9, 0.5)
    np.testing.assert_allclose(got[:, 0], np.interp(x, nodes, t.moment_arm_m), rtol=0, atol=1e-12)
    version, sha, flimit = res[-1].split()
    assert int(version) == t.version and sha == t.design_hash and float(flimit) == t.limits["force_limit_N"]


def test_csv_and_json_hold_the_same_numbers(tables, tmp_path):
    paths = write_tables(tables, tmp_path / "csv", "csv")
    assert {p.name for p in paths} == {"knee_tables.csv", "belt_y_to_f.csv", "belt_f_to_y.csv", "limits.csv",
                                      "eq6_deg.csv"}
    knee = np.loadtxt(tmp_path / "csv" / "knee_tables.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(knee[:, 1], tables.moment_arm_m)
    (p,) = write_tables(tables, tmp_path / "json", "json")
    d = json.loads(p.read_text())
    assert d["moment_arm_m"] == list(tables.moment_arm_m) and d["design_hash"] == tables.design_hash
    assert all(math.isfinite(v) for v in d["limits"].values())


def test_refuses_to_overwrite(tables, tmp_path):
    write_tables(tables, tmp_path, "json")
    with pytest.raises(ex.InputError, match=r"exo_tables\.json exists; pass --force"):
        write_tables(tables, tmp_path, "json")
    write_tables(tables, tmp_path, "json", force=True)
    with pytest.raises(ex.InputError, match=r"--format = 'xml' is not one of \('c', 'csv', 'json'\)"):
        write_tables(tables, tmp_path, "xml")
    assert FORMATS == ("c", "csv", "json")


def test_bad_design_tables_are_refused(reference_design):
    la = np.array(reference_design.moment_arm_m)
    la[7] = np.nan
    with pytest.raises(ex.InputError, match=r"moment_arm_m\[7\] = nan is not finite"):
        firmware_tables(reference_design.replace(moment_arm_m=la))


C_CRC = r"""
#include <stdio.h>
#include <string.h>
#include "exo_tables.h"
int main(int argc, char **argv) {
    printf("%08X %08X\n", (unsigned)exo_tables_crc32(), (unsigned)EXO_TABLES_CRC32);
    double nan_in = exo_interp(EXO_MOMENT_ARM_M, EXO_N_THETA, EXO_THETA0_DEG, EXO_DTHETA_DEG, NAN);
    double inf_in = exo_interp(EXO_MOMENT_ARM_M, EXO_N_THETA, EXO_THETA0_DEG, EXO_DTHETA_DEG, INFINITY);
    printf("%d %d\n", isnan(nan_in) != 0, isnan(inf_in) != 0);
    printf("%d\n", argc > 1 && strcmp(EXO_DESIGN_NAME, argv[1]) == 0);
    return 0;
}
"""


def _build(tables, tmp_path, cc_flags=()):
    write_tables(tables, tmp_path, "c", force=True)
    (tmp_path / "crc.c").write_text(C_CRC)
    exe = tmp_path / "crc"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Werror", *cc_flags, "-o", str(exe), str(tmp_path / "crc.c"), "-lm"],
                   check=True, cwd=tmp_path, capture_output=True)
    return exe


@pytest.mark.skipif(CC is None, reason="no system C compiler")
def test_c_crc_nan_guard_and_escaped_name(reference_design, tmp_path):
    """Review finding 11: the header's CRC-32 over every table, the limits and the gains equals zlib's over the
    same doubles (an independent implementation), and changes when one table value is corrupted in the
    header; exo_interp returns NaN for NaN and inf (no undefined cast of NaN to int);
    a design name with quotes, a backslash, a comment end and a newline is escaped, and reads back equal."""
    import zlib
    from exodesign.control.firmware import tables_crc32

    name = 'my "knee" \\ */ v2\nx'
    bad = reference_design.replace(name="exo")
    object.__setattr__(bad, "name", name)  # past the record's own name rules: the header must still be safe
    t = firmware_tables(bad)
    raw = b"".join(np.asarray(a, dtype="<f8").tobytes() for a in (
        t.moment_arm_m, t.path_m, t.wrap_rad, t.belt_force_N, t.belt_elongation, list(t.limits.values()), t.eq6_deg))
    assert tables_crc32(t) == zlib.crc32(raw)
    exe = _build(t, tmp_path)
    out = subprocess.run([str(exe), name], capture_output=True, text=True, check=True).stdout.split("\n")
    got, want = out[0].split()
    assert got == want == f"{tables_crc32(t):08X}"
    assert out[1] == "1 1" and out[2] == "1"
    # one corrupted value in the generated header: the firmware's CRC no longer matches
    h = (tmp_path / "exo_tables.h").read_text()
    first = f"{float(t.moment_arm_m[3]):.17g}"
    (tmp_path / "exo_tables.h").write_text(h.replace(first, f"{float(t.moment_arm_m[3]) * 1.001:.17g}", 1))
    (tmp_path / "crc.c").write_text(C_CRC)
    subprocess.run([CC, "-std=c99", "-O2", "-o", str(exe), str(tmp_path / "crc.c"), "-lm"], check=True, cwd=tmp_path)
    got, want = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")[0].split()
    assert got != want


def test_interp_uniform_of_a_non_finite_argument_is_nan(tables):
    for x in (math.nan, math.inf, -math.inf):
        assert math.isnan(interp_uniform(tables.moment_arm_m, 0.0, 0.5, x))


def test_write_tables_is_all_or_nothing(tables, tmp_path, monkeypatch):
    """Review finding 13: a failure while writing the third of five CSV files leaves no file and no staging
    folder behind (write_tables used directly, not only through the CLI)."""
    from pathlib import Path

    real = Path.write_text
    calls = []

    def failing(self, *a, **k):
        calls.append(self.name)
        if len(calls) == 3:
            raise OSError("disk full (injected)")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", failing)
    with pytest.raises(OSError, match="disk full"):
        write_tables(tables, tmp_path / "out", "csv")
    monkeypatch.undo()
    assert len(calls) == 3 and not (tmp_path / "out").exists() and list(tmp_path.iterdir()) == []
    assert len(write_tables(tables, tmp_path / "out", "csv")) == 5
