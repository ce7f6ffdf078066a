"""Property-based fuzz of the inputs: config loader, packing readers, CLI.

The property everywhere: the input is accepted (a valid config / packing /
exit 0 with output), or refused with ONE line: a pendular error (ConfigError,
DomainError) from the Python API, or exit status 2 with a single ``Error: ...``
line from the CLI. Never another exception, a traceback, a signal, or a
half-written file.

PENDULAR_FUZZ_SCALE=N multiplies the number of examples (a longer hunt).
Each target counts its outcomes in ``TALLY`` (printed at the end of the module
with ``-s``), so a run shows how many examples were accepted and refused.
"""

from __future__ import annotations

import math
import os
import re
from collections import Counter
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from pendular.config import SECTIONS, RunConfig, config_from_toml, load_config
from pendular.errors import ConfigError, DomainError

TALLY: Counter = Counter()


def fuzz(n: int):
    """Hypothesis settings of one target: ``n`` examples, no deadline, no example database in the tree."""
    n *= max(1, int(os.environ.get("PENDULAR_FUZZ_SCALE", "1")))   # a longer hunt: PENDULAR_FUZZ_SCALE=10
    return settings(max_examples=n, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module", autouse=True)
def _report_tally():
    yield
    if TALLY:
        print("\nfuzz tally:", dict(sorted(TALLY.items())))


def _one_line(msg: str) -> bool:
    return bool(msg) and "\n" not in msg and "Traceback" not in msg


# ---------------------------------------------------------------------------
# (a) config loader
# ---------------------------------------------------------------------------

_KEYS = {name: sorted(model.model_fields) for name, model in SECTIONS.items()}

_scalar_literal = st.one_of(
    st.integers(min_value=-(2 ** 63), max_value=2 ** 63 - 1).map(str),
    st.sampled_from(["0", "-0", "1", "3", "-1", "894", "895", "100001", "9223372036854775807",
                     "18446744073709551616", "1e300", "-1e300", "1e-320", "5e-324", "0.0", "-0.0",
                     "nan", "+nan", "-nan", "inf", "+inf", "-inf", "85.0", "85.000001", "true", "false",
                     "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z", "0x10", "0o17", "0b101", "1_000"]),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: repr(x).replace("nan", "nan").replace(
        "inf", "inf")).filter(lambda s: re.fullmatch(r"[-+]?(nan|inf|\d+(\.\d+)?(e[-+]?\d+)?)", s) is not None),
    st.text(max_size=30).map(lambda s: '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
                             .replace("\r", "\\r").replace("\t", "\\t") + '"'),
    st.sampled_from(['"lattice"', '"packing"', '"bed"', '"prepare"', '"exponential"', '"network"',
                     '"meanfield"', '"rkc"', '"euler"', '"default"', '"fine"', '"exact"', '"willett"',
                     '"numba"', '"numpy"', '"auto"', '"csv"', '"lammps"', '"run.nc"', '""',
                     '"' + "x" * 5000 + '"', '"' + "a/" * 3000 + '"', '"\\u0000"']),
)

_literal = st.recursive(
    _scalar_literal,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.dictionaries(st.sampled_from(["a", "n_beads", "L", "theta_a_deg", "x"]), inner, max_size=3)
        .map(lambda d: "{" + ", ".join(f"{k} = {v}" for k, v in d.items()) + "}"),
    ),
    max_leaves=8,
)


@st.composite
def toml_documents(draw) -> str:
    lines: list[str] = []
    for section in draw(st.lists(st.sampled_from([*SECTIONS, "bogus", "network.sub"]), max_size=5, unique=True)):
        if section == "sweep" and draw(st.booleans()):
            for _ in range(draw(st.integers(0, 2))):
                lines.append("[[sweep.agitation]]")
                for key in draw(st.lists(st.sampled_from(_KEYS["prepare"]), max_size=3, unique=True)):
                    lines.append(f"{key} = {draw(_literal)}")
            continue
        lines.append(f"[{section}]")
        keys = _KEYS.get(section.split(".")[0], ["x"])
        for key in draw(st.lists(st.sampled_from([*keys, "unknown_key"]), max_size=5, unique=True)):
            lines.append(f"{key} = {draw(_literal)}")
    if draw(st.integers(0, 9)) == 0:   # damage the text itself
        text = "\n".join(lines)
        k = draw(st.integers(0, len(text)))
        return text[:k] + draw(st.sampled_from(["=", "[", "]]", "\x00", '"', "\n[a]\n[a]\n", "\ud800"[:0] + "é"]))
    return "\n".join(lines) + "\n"


def _check_config(text: str, via_file: Path | None = None) -> None:
    try:
        if via_file is not None:
            via_file.write_bytes(text.encode("utf-8", "surrogatepass"))
            cfg = load_config(via_file)
        else:
            cfg = config_from_toml(text)
    except ConfigError as exc:
        assert _one_line(str(exc)), repr(str(exc))
        TALLY["config: ConfigError"] += 1
        return
    assert isinstance(cfg, RunConfig)
    TALLY["config: valid"] += 1
    # a valid configuration: every number finite
    for name in SECTIONS:
        sec = getattr(cfg, name)
        if sec is None:
            continue
        for v in sec.model_dump().values():
            if isinstance(v, float):
                assert math.isfinite(v)


@fuzz(250)
@given(toml_documents())
@example("[network]\nL = nan\n")
@example("[integrator]\nt_end = inf\n")
@example("[hysteresis]\ntheta_r_deg = 1e300\n")
@example("[sweep]\nagitation = [{n_beads = {a = 1}}]\n")
@example("[output]\npdf_times = [nan]\n")
@example("[runtime]\nseed = 18446744073709551616\n")
def test_fuzz_config_from_toml(text):
    _check_config(text)


@fuzz(40)
@given(toml_documents())
@example("[network]\nL = 3\n" + "a = [" * 2000 + "]" * 2000 + "\n")
def test_fuzz_load_config(tmp_path, text):
    _check_config(text, tmp_path / "c.toml")


# ---------------------------------------------------------------------------
# (b) packing readers
# ---------------------------------------------------------------------------

_CSV = """# box 0 0 0 6 6 6
x,y,z,r
1.0,1.0,1.0,1.0
3.0,1.0,1.0,1.0
1.0,3.0,1.0,0.9
4.0,4.0,4.0,0.8
"""

_DUMP = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
4
ITEM: BOX BOUNDS pp pp pp
0 6
0 6
0 6
ITEM: ATOMS id type x y z radius
1 1 1.0 1.0 1.0 1.0
2 1 3.0 1.0 1.0 1.0
3 1 1.0 3.0 1.0 0.9
4 1 4.0 4.0 4.0 0.8
"""

_NUMBERS = re.compile(r"-?\d+(\.\d+)?")


@st.composite
def mutated(draw, base: str) -> bytes:
    data = base
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut_line", "truncate", "number", "drop_column", "dup_line",
                                   "insert", "swap_lines"]))
        lines = data.splitlines(keepends=True)
        if op == "flip" and data:
            b = bytearray(data.encode("utf-8", "surrogateescape"))
            k = draw(st.integers(0, len(b) - 1))
            b[k] ^= 1 << draw(st.integers(0, 7))
            data = b.decode("utf-8", "surrogateescape")
        elif op == "cut_line" and lines:
            k = draw(st.integers(0, len(lines) - 1))
            del lines[k]
            data = "".join(lines)
        elif op == "truncate":
            data = data[:draw(st.integers(0, len(data)))]
        elif op == "number":
            spans = [m.span() for m in _NUMBERS.finditer(data)]
            if spans:
                a, b = draw(st.sampled_from(spans))
                rep = draw(st.sampled_from(["nan", "inf", "-inf", "1e300", "-1e300", "abc", "", "0", "-0",
                                            "1e-320", "99999999999999999999", "0x1p3", "1,5", "NaN"]))
                data = data[:a] + rep + data[b:]
        elif op == "drop_column" and lines:
            col = draw(st.integers(0, 5))
            out = []
            for ln in lines:
                parts = re.split(r"([,\s]+)", ln.rstrip("\n"))
                vals = parts[0::2]
                if len(vals) > col and not ln.startswith("#"):
                    del vals[col]
                    sep = "," if "," in ln else " "
                    ln = sep.join(vals) + "\n"
                out.append(ln)
            data = "".join(out)
        elif op == "dup_line" and lines:
            k = draw(st.integers(0, len(lines) - 1))
            lines.insert(k, lines[k])
            data = "".join(lines)
        elif op == "insert":
            k = draw(st.integers(0, len(data)))
            data = data[:k] + draw(st.sampled_from(["\x00", "\ufeff", "ITEM: ", ",", " ", "\n", "\r\n", "#",
                                                    "ITEM: ATOMS id x\n", "x" * 300])) + data[k:]
        elif op == "swap_lines" and len(lines) > 1:
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
            data = "".join(lines)
    return data.encode("utf-8", "surrogateescape")


def _check_packing(path: Path, data: bytes, **kw) -> None:
    from pendular.io.packings import read_packing

    path.write_bytes(data)
    try:
        pk = read_packing(path, **kw)
    except (DomainError, ConfigError) as exc:
        assert _one_line(str(exc)), repr(str(exc))
        TALLY[f"packing {path.suffix}: refused"] += 1
        return
    TALLY[f"packing {path.suffix}: read"] += 1
    import numpy as np

    assert pk.n_beads >= 1
    assert np.all(np.isfinite(pk.centres)) and np.all(np.isfinite(pk.radii)) and np.all(pk.radii > 0)


def test_small_packings_are_valid(tmp_path):
    _check_packing(tmp_path / "p.csv", _CSV.encode())
    _check_packing(tmp_path / "p.dump", _DUMP.encode())
    assert TALLY["packing .csv: read"] >= 1 and TALLY["packing .dump: read"] >= 1


@fuzz(200)
@given(mutated(_CSV))
@example(_CSV.replace("1.0,1.0,1.0,1.0", "1e300,1.0,1.0,1.0").encode())     # found: scipy overflow ValueError
@example(_CSV.replace("# box 0 0 0 6 6 6", "# box 0 0 0 1e300 6 6").encode())
def test_fuzz_read_csv(tmp_path, data):
    _check_packing(tmp_path / "p.csv", data)


@fuzz(200)
@given(mutated(_DUMP))
@example(_DUMP.replace("4\nITEM: BOX", "99999999999999999999\nITEM: BOX").encode())
@example(_DUMP.replace("0 6\n0 6\n0 6", "0 1e300\n0 6\n0 6").encode())
@example(_DUMP.replace("4 1 4.0 4.0", "4 1 -1e300 4.0").encode())
def test_fuzz_read_lammps_dump(tmp_path, data):
    _check_packing(tmp_path / "p.dump", data)


# ---------------------------------------------------------------------------
# (c) the CLI
# ---------------------------------------------------------------------------

_float_text = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e300", "-1e300", "-0", "0", "1e-320", "1", "-1", "0.5",
                     "85", "90", "180", "1e6", "abc", "", " ", "1,5", "0x10", "1_0"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10 ** 30, 10 ** 30).map(str),
)
_int_text = st.one_of(st.sampled_from(["0", "-1", "1", "3", "2", "20", "894", "895", "10000000000000000000000",
                                       "nan", "1.5", "abc", ""]), st.integers(-10 ** 20, 10 ** 20).map(str))
_str_text = st.one_of(st.text(max_size=20).filter(lambda s: "\x00" not in s),
                      st.sampled_from(["x" * 300, "rkc", "euler", "numba", "numpy", "default", "network"]))


def _check_cli(args: list[str], tmp: Path, what: str) -> None:
    from pendular.cli import main

    before = set(os.listdir(tmp))
    r = CliRunner().invoke(main, args, catch_exceptions=True)
    out = r.output
    assert "Traceback" not in out, out
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"{what} {args!r} raised {type(r.exception).__name__}: {r.exception}") from r.exception
    assert r.exit_code in (0, 2), (args, r.exit_code, out)
    if r.exit_code == 2:
        lines = [ln for ln in out.splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith("Error: ")]
        # exactly one line, click's own usage errors (a non-number for a FLOAT option, ...) included
        assert len(errors) == 1 and len(lines) == 1, (args, out)
        TALLY[f"cli {what}: exit 2"] += 1
    else:
        TALLY[f"cli {what}: exit 0"] += 1
    # never a half-written file: no temporary file left behind
    left = [n for n in set(os.listdir(tmp)) - before if n.endswith(".tmp")]
    assert not left, left


@st.composite
def bridge_args(draw) -> list[str]:
    args = ["bridge"]
    good = {"-S": st.floats(0, 0.3), "-V": st.floats(1e-3, 0.2), "--theta": st.floats(0, 85),
            "--beta": st.floats(5, 40), "--r1": st.floats(0.5, 1), "--r2": st.floats(0.5, 1)}
    plausible = draw(st.booleans())    # half of the draws: -V and one angle in range (mostly valid)
    if plausible:
        args += ["-V", draw(good["-V"].map(repr))]
        opt = draw(st.sampled_from(["--theta", "--beta"]))
        args += [opt, draw(good[opt].map(repr))]
    for opt in ("-S", "-V", "--theta", "--beta", "--r1", "--r2"):
        if opt not in args and draw(st.booleans()):
            args += [opt, draw(good[opt].map(repr) if plausible else st.one_of(good[opt].map(repr), _float_text))]
    if draw(st.booleans()):
        args.append("--json")
    return args


@fuzz(150)
@given(bridge_args())
@example(["bridge", "-V", "0.01", "--theta", "nan"])
@example(["bridge", "-V", "1e300", "--theta", "20"])
@example(["bridge", "-V", "0.01", "--beta", "-0", "--r1", "inf"])
def test_fuzz_cli_bridge(tmp_path, args):
    _check_cli(args, tmp_path, "bridge")


@st.composite
def timescales_args(draw) -> list[str]:
    args = ["timescales"]
    for opt in ("--R0", "--gamma", "--eta", "--h0", "--T0", "--p-sat", "--n-liquid", "--n-vapour",
                "--diffusivity", "--delta-rho"):
        if draw(st.integers(0, 2)) == 0:
            args += [opt, draw(_float_text)]
    for flag in ("--water", "--json"):
        if draw(st.booleans()):
            args.append(flag)
    return args


@fuzz(150)
@given(timescales_args())
@example(["timescales", "--T0", "0"])
@example(["timescales", "--h0", "1e300", "--water", "--json"])
def test_fuzz_cli_timescales(tmp_path, args):
    _check_cli(args, tmp_path, "timescales")


@fuzz(40)
@given(toml_documents())
def test_fuzz_cli_config_show(tmp_path, text):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text, encoding="utf-8", errors="surrogatepass")
    _check_cli(["config", "show", str(cfg)], tmp_path, "config show")


def test_cli_config_show_defaults(tmp_path):
    _check_cli(["config", "show"], tmp_path, "config show")


@st.composite
def run_args(draw) -> list[str]:
    # a valid draw must finish fast: L = 3 (or a refused L) and a tiny t_end (or a refused one)
    args = ["run", "setup-b", "--no-progress", "--backend", "numpy"]
    plausible = draw(st.integers(0, 1)) == 0     # half of the draws: every option in range (mostly valid)
    tiny = st.floats(1e-7, 1e-5).map(repr)
    if plausible:
        args += ["--L", "3", "--t-end", draw(tiny)]
    else:
        args += ["--L", draw(st.one_of(st.just("3"), _int_text.filter(
            lambda s: not (s.strip().lstrip("+").isdigit() and 4 <= int(s) <= 894))))]
        args += ["--t-end", draw(st.one_of(st.sampled_from(["1e-5", "nan", "inf", "-0", "0", "-1", "1e300", "abc"]),
                                           tiny))]
    good = {"--mean-volume": st.floats(1e-3, 0.5), "--theta-r": st.floats(0, 40), "--theta-a": st.floats(40, 85),
            "--rtol": st.floats(1e-6, 1e-2), "--conductance": st.floats(0.1, 10), "--checkpoint-every": st.floats(1, 10)}
    for opt in good:
        if draw(st.integers(0, 2)) == 0:
            args += [opt, draw(good[opt].map(repr) if plausible else st.one_of(good[opt].map(repr), _float_text))]
    for opt in ("--n-times", "--seed", "--threads"):
        if draw(st.integers(0, 2)) == 0:
            args += [opt, draw(st.integers(2, 30).map(str) if plausible else st.one_of(
                st.integers(2, 30).map(str), _int_text.filter(lambda s: not (s.isdigit() and 200 < int(s) <= 100000))))]
    if draw(st.integers(0, 3)) == 0:
        args += ["--integrator", draw(st.sampled_from(["rkc", "euler"]) if plausible else _str_text)]
    return args


@fuzz(60)
@given(run_args())
@example(["run", "setup-b", "--no-progress", "--L", "3", "--t-end", "1e-5", "--mean-volume", "nan"])
@example(["run", "setup-b", "--no-progress", "--L", "3", "--t-end", "1e-5"])
def test_fuzz_cli_run_setup_b(tmp_path, args):
    out = tmp_path / "r.nc"
    if out.exists():
        out.unlink()
    _check_cli([*args, "--out", str(out)], tmp_path, "run setup-b")
    if out.exists():
        import xarray as xr

        with xr.open_dataset(out) as ds:      # a complete results file
            assert ds.sizes.get("time", 0) >= 2


@st.composite
def prepare_args(draw) -> list[str]:
    args = ["prepare", "--no-progress"]
    valid_size = draw(st.booleans())
    if valid_size:    # small enough to run: n_beads <= 20, 1 cycle, few steps
        args += ["--n-beads", str(draw(st.integers(1, 20))), "--cycles", "1", "--steps-per-cycle", "10",
                 "--gamma", "0.01", "--box-xy", draw(st.sampled_from(["10", "12"]))]
    else:             # an invalid value somewhere, so nothing is prepared
        bad = draw(st.sampled_from([("--n-beads", "0"), ("--n-beads", "-5"), ("--W", "0.3"), ("--W", "nan"),
                                    ("--r-pol", "0"), ("--r-pol", "inf"), ("--mu", "-1"), ("--tol", "0"),
                                    ("--frequency", "0"), ("--steps-per-cycle", "5"), ("--theta-a", "90"),
                                    ("--R-plus", "1e300"), ("--v-new", "nan"), ("--cycles", "-1"),
                                    ("--gamma", "1e300")]))
        args += [*bad, "--n-beads" if bad[0] != "--n-beads" else "--cycles", "20" if bad[0] != "--n-beads" else "1"]
    good = {"--r-pol": st.floats(0.5, 1), "--W": st.floats(0.005, 0.05), "--mu": st.floats(0, 1),
            "--theta-a": st.floats(0, 85), "--tol": st.floats(1e-4, 1e-2), "--v-new": st.floats(1e-5, 1e-3)}
    for opt in good:
        if draw(st.integers(0, 3)) == 0 and opt not in args:
            args += [opt, draw(good[opt].map(repr) if valid_size else _float_text)]
    if draw(st.integers(0, 3)) == 0:
        args += ["--seed", draw(st.integers(0, 99).map(str) if valid_size else _int_text)]
    return args


@fuzz(25)
@given(prepare_args())
def test_fuzz_cli_prepare(tmp_path, args):
    _check_cli([*args, "--out", str(tmp_path / "bed.nc")], tmp_path, "prepare")
