"""The one configuration schema: strict types, ranges at both edges, cross-checks, one-line errors,
TOML round trip, files (binary, deeply nested), long paths, CLI option mapping and the generated docs.

The expected keys, ranges and option mapping below are written out by hand (from docs/DESIGN.md and
PrepareConfig), not read from the schema, so a wrong range or a missing key in the schema fails here.
"""

import math
import os
from pathlib import Path

import pytest

from pendular.config import (OPTION_KEYS, RunConfig, check_output_writable, config_from_dict, config_from_options,
                             config_from_toml, config_to_dict, config_to_toml, load_config, load_experiment,
                             replace_options, replace_sections, schema_markdown)
from pendular.errors import ConfigError

GOOD = """
[network]
source = "lattice"
L = 12
[liquid]
mean_volume = 0.03
[hysteresis]
theta_r_deg = 7
theta_a_deg = 22.5
[transport]
model = "meanfield"
[integrator]
name = "euler"
t_end = 0.5
[output]
path = "x.nc"
pdf_times = [0.0, 0.1, 0.5]
[runtime]
seed = 42
progress = false
"""

#: every section and key of the schema (DESIGN.md, issue 10)
KEYS = {
    "network": ["source", "L", "path", "format", "length_unit", "overlap_tolerance", "bridge_gap", "frame"],
    "liquid": ["mean_volume", "distribution"],
    "hysteresis": ["theta_r_deg", "theta_a_deg"],
    "transport": ["model", "conductance"],
    "table": ["preset"],
    "integrator": ["name", "rtol", "atol", "t_end"],
    "events": ["rupture", "beyond"],
    "output": ["path", "n_times", "t_first", "pdf_times", "n_volume_bins", "n_initial_bins", "theta_class_deg", "save_state",
               "checkpoint", "checkpoint_every", "T0_s"],
    "runtime": ["threads", "backend", "progress", "seed"],
    "prepare": ["n_beads", "r_pol", "R_plus_m", "density", "W", "theta_a_deg", "mu", "gamma", "frequency_hz",
                "amplitude_m", "cycles", "seed", "box_xy", "steps_per_cycle", "tol", "max_iter", "v_new",
                "settle_ke", "max_settle_s", "ordering", "flow", "T0_s", "theta_r_deg", "flow_every"],
    "trajectory": ["files", "dt_s", "T0_s", "h0_m", "R0_m", "v_new"],
    "sweep": ["dtheta_deg", "models", "r_pol", "agitation"],
}

# key, type, lo, hi, lo_open, hi_open; companions: other keys that make the edge value consistent
NO_WALL = {"prepare": {"cycles": 0}}  # the CD wall-step check is off without agitation
RANGES = [
    ("network.L", int, 3, 894, False, False, {}),
    ("network.length_unit", float, 0.0, 1e12, False, False, {}),
    ("network.overlap_tolerance", float, 0.0, 0.5, False, False, {}),
    ("network.bridge_gap", float, 0.0, 1e6, False, False, {}),
    ("network.frame", int, -2 ** 31, 2 ** 31 - 1, False, False, {}),
    ("liquid.mean_volume", float, 0.0, 1.0, True, False, {}),
    ("hysteresis.theta_r_deg", float, 0.0, 85.0, False, False, {"hysteresis": {"theta_a_deg": 85.0}}),
    ("hysteresis.theta_a_deg", float, 0.0, 85.0, False, False, {"hysteresis": {"theta_r_deg": 0.0}}),
    ("transport.conductance", float, 0.0, 1e6, True, False, {}),
    ("integrator.rtol", float, 1e-14, 0.5, False, False, {}),
    ("integrator.atol", float, 0.0, 1e6, False, False, {}),
    ("integrator.t_end", float, 0.0, 1e12, True, False, {}),
    ("output.n_times", int, 2, 100000, False, False, {}),
    ("output.t_first", float, 0.0, 1e12, True, False, {}),
    ("output.n_volume_bins", int, 2, 10000, False, False, {}),
    ("output.n_initial_bins", int, 1, 1000, False, False, {}),
    ("output.theta_class_deg", float, 0.0, 45.0, True, False, {}),
    ("output.checkpoint_every", float, 0.0, 1e9, True, False, {}),
    ("output.T0_s", float, 0.0, 1e15, True, False, {}),
    ("runtime.threads", int, 1, 1024, False, False, {}),
    ("runtime.seed", int, 0, 2 ** 63 - 1, False, False, {}),
    # PrepareConfig.__post_init__ ranges
    ("prepare.n_beads", int, 1, 10 ** 7, False, False, NO_WALL),
    ("prepare.r_pol", float, 0.0, 1.0, True, False, NO_WALL),
    ("prepare.R_plus_m", float, 1e-7, 1.0, False, False, NO_WALL),
    ("prepare.density", float, 0.0, 1e5, True, False, NO_WALL),
    ("prepare.W", float, 0.0, 0.3, True, True, NO_WALL),
    ("prepare.theta_a_deg", float, 0.0, 85.0, False, False, {"prepare": {"cycles": 0, "theta_r_deg": 0.0}}),
    ("prepare.T0_s", float, 0.0, 1e30, True, False, NO_WALL),
    ("prepare.theta_r_deg", float, 0.0, 85.0, False, False, {"prepare": {"cycles": 0, "theta_a_deg": 85.0}}),
    ("prepare.flow_every", int, 1, 10 ** 6, False, False, NO_WALL),
    ("prepare.mu", float, 0.0, 10.0, False, False, NO_WALL),
    ("prepare.gamma", float, 0.0, 100.0, False, False, NO_WALL),
    ("prepare.frequency_hz", float, 0.0, 1e5, True, False, NO_WALL),
    ("prepare.amplitude_m", float, 0.0, 1.0, False, False, NO_WALL),
    ("prepare.cycles", int, 0, 10 ** 6, False, False, {}),
    ("prepare.box_xy", float, 0.0, 1e5, False, False, NO_WALL),
    ("prepare.steps_per_cycle", int, 10, 10 ** 6, False, False, NO_WALL),
    ("prepare.tol", float, 0.0, 0.1, True, False, NO_WALL),
    ("prepare.max_iter", int, 1, 10 ** 7, False, False, NO_WALL),
    ("prepare.v_new", float, 0.0, 1.0, True, False, NO_WALL),
    ("prepare.settle_ke", float, 0.0, 1.0, True, False, NO_WALL),
    ("prepare.max_settle_s", float, 0.0, 1e4, True, False, NO_WALL),
]
NUMERIC = [r[:2] for r in RANGES] + [("prepare.seed", int)]

CHOICES = {
    "network.source": ["lattice", "packing", "bed", "prepare"],
    "network.format": ["auto", "csv", "lammps", "bed"],
    "liquid.distribution": ["exponential", "bed"],
    "transport.model": ["network", "meanfield"],
    "table.preset": ["default", "fine"],
    "events.rupture": ["exact", "willett"],
    "events.beyond": ["rupture", "error"],
    "runtime.backend": ["numba", "numpy"],
}


def _data(key, value, companions=None):
    d = {s: dict(v) for s, v in (companions or {}).items()}
    section, name = key.split(".")
    d.setdefault(section, {})[name] = value
    if key == "network.source" and value in ("packing", "bed"):
        d["network"]["path"] = "some.file"
    return d


def _error(data=None, text=None, **kw) -> str:
    with pytest.raises(ConfigError) as exc:
        if text is not None:
            config_from_toml(text, **kw)
        else:
            config_from_dict(data, **kw)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    for pyd in ("validation error", "For further information", "Input should", "pydantic"):
        assert pyd not in msg, msg
    return msg


# ---------------------------------------------------------------------------
# parsing, defaults, radians
# ---------------------------------------------------------------------------

def test_good_config_parses_and_converts_degrees_to_radians():
    cfg = config_from_toml(GOOD)
    assert cfg.network.L == 12 and cfg.network.n_bridges == 3 * 12 ** 3
    assert cfg.network.kind == "cubic"  # compatibility name of the old schema
    assert cfg.hysteresis.theta_r == pytest.approx(7 * math.pi / 180, rel=1e-15)
    assert cfg.hysteresis.theta_a == pytest.approx(22.5 * math.pi / 180, rel=1e-15)
    assert cfg.hysteresis.dtheta_deg == pytest.approx(15.5)
    assert isinstance(cfg.hysteresis.theta_r_deg, float)  # int in the file, float inside
    assert cfg.output.pdf_times == (0.0, 0.1, 0.5)
    assert cfg.transport.model == "meanfield" and cfg.runtime.seed == 42
    assert cfg.integrator.rtol == RunConfig().integrator.rtol
    assert cfg.sweep is None


def test_defaults_are_the_documented_ones():
    c = RunConfig()
    assert (c.network.source, c.network.L, c.network.path, c.network.format) == ("lattice", 20, "", "auto")
    assert (c.network.length_unit, c.network.overlap_tolerance, c.network.bridge_gap, c.network.frame) == \
        (0.0, 0.05, 0.0, -1)
    assert (c.liquid.mean_volume, c.liquid.distribution) == (0.02, "exponential")
    assert (c.hysteresis.theta_r_deg, c.hysteresis.theta_a_deg) == (7.0, 32.0)
    assert (c.transport.model, c.transport.conductance, c.table.preset) == ("network", 1.0, "default")
    assert (c.integrator.name, c.integrator.rtol, c.integrator.atol, c.integrator.t_end) == ("rkc", 1e-4, 0.0, 1.0)
    assert (c.events.rupture, c.events.beyond) == ("exact", "rupture")
    o = c.output
    assert (o.path, o.n_times, o.t_first, o.pdf_times, o.n_volume_bins, o.n_initial_bins) == \
        ("run.nc", 60, 1e-5, (), 40, 10)
    assert (o.save_state, o.checkpoint, o.checkpoint_every, o.T0_s) == (False, "", 300.0, 2.1e5)
    r = c.runtime
    assert (r.threads, r.backend, r.progress, r.seed) == (2, "numba", True, 1)


def test_schema_has_exactly_the_design_keys():
    d = config_to_dict(RunConfig(sweep={}))
    assert list(d) == list(KEYS)
    for section, keys in KEYS.items():
        assert list(d[section]) == keys, section


def test_prepare_section_matches_prepare_config():
    from dataclasses import asdict, fields

    from pendular.particles.prepare import PrepareConfig

    assert [f.name for f in fields(PrepareConfig)] == KEYS["prepare"]
    assert config_to_dict(RunConfig())["prepare"] == asdict(PrepareConfig())
    cfg = config_from_dict({"prepare": {"n_beads": 400, "gamma": 6.0, "seed": 7}})
    pc = cfg.prepare.to_prepare_config()
    assert isinstance(pc, PrepareConfig) and (pc.n_beads, pc.gamma, pc.seed) == (400, 6.0, 7)
    assert type(cfg.prepare).from_prepare_config(pc) == cfg.prepare


def test_config_is_frozen_and_hashable():
    a, b = config_from_toml(GOOD), config_from_toml(GOOD)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != RunConfig()
    with pytest.raises(Exception):
        a.network = RunConfig().network
    with pytest.raises(Exception):
        a.network.L = 5
    assert a.network.L == 12


# ---------------------------------------------------------------------------
# round trip
# ---------------------------------------------------------------------------

def test_toml_round_trip_is_exact():
    cfg = config_from_toml(GOOD)
    assert config_from_toml(config_to_toml(cfg)) == cfg
    assert config_from_toml(config_to_toml(RunConfig())) == RunConfig()
    odd = config_from_options(mean_volume=0.1 + 0.2, out='we"ird\\name \u00e9.nc', theta_a=31.000000000000004,
                              seed=2 ** 63 - 1, t_end=1e12, rtol=1e-14)
    back = config_from_toml(config_to_toml(odd))
    assert back == odd and back.liquid.mean_volume == 0.1 + 0.2 and back.output.path == odd.output.path


def test_round_trip_with_every_section_changed():
    data = {
        "network": {"source": "prepare", "path": "bed.nc", "format": "bed", "length_unit": 2.5,
                    "overlap_tolerance": 0.1, "bridge_gap": 0.05, "frame": 3},
        "liquid": {"mean_volume": 0.05, "distribution": "bed"},
        "hysteresis": {"theta_r_deg": 0.0, "theta_a_deg": 85.0},
        "transport": {"model": "meanfield", "conductance": 2.0},
        "table": {"preset": "fine"},
        "integrator": {"name": "euler", "rtol": 1e-6, "atol": 1e-9, "t_end": 100.0},
        "events": {"rupture": "willett", "beyond": "error"},
        "output": {"path": "out/r.nc", "n_times": 7, "t_first": 0.5, "pdf_times": [0.0, 1.0, 100.0],
                   "n_volume_bins": 3, "n_initial_bins": 1, "save_state": True, "checkpoint": "ck.nc",
                   "checkpoint_every": 1.5, "T0_s": 10.0},
        "runtime": {"threads": 16, "backend": "numpy", "progress": False, "seed": 0},
        "prepare": {"n_beads": 300, "r_pol": 1.0, "gamma": 6.0, "steps_per_cycle": 300},
        "sweep": {"dtheta_deg": [0.0, 85.0], "models": ["meanfield"], "r_pol": [1.0],
                  "agitation": [{"gamma": 1.5}, {}, {"gamma": 3.0, "frequency_hz": 20.0, "steps_per_cycle": 420}]},
    }
    cfg = config_from_dict(data)
    text = config_to_toml(cfg)
    assert config_from_toml(text) == cfg
    d = config_to_dict(cfg)
    for section, keys in data.items():
        for k, v in keys.items():
            assert d[section][k] == v, (section, k)
    assert [p.gamma for p in cfg.agitations()] == [1.5, 6.0, 3.0]
    assert cfg.agitations()[2].frequency_hz == 20.0 and cfg.agitations()[2].n_beads == 300


# ---------------------------------------------------------------------------
# strictness: unknown keys, types, finite numbers
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("section", list(KEYS))
def test_unknown_key_in_every_section_is_named_with_the_allowed_keys(section):
    msg = _error({section: {"bogus_key": 3}})
    assert f"{section}.bogus_key" in msg and "3" in msg
    for k in KEYS[section]:
        assert k in msg, (k, msg)


def test_unknown_key_in_an_agitation_entry():
    msg = _error({"sweep": {"agitation": [{"gamma": 1.0}, {"gama": 1.0}]}})
    assert "sweep.agitation[1].gama" in msg and "gamma" in msg


@pytest.mark.parametrize("text, words", [
    ("[networks]\nL = 3", ["[networks]", "allowed sections", "network", "prepare", "sweep"]),
    ("[output]\npath='a.nc'\n[output.extra]\nx=1", ["output.extra"]),
    ("[network]\nkind = 'cubic'", ["network.kind", "source"]),
    ("[run]\nt_end = 1.0", ["[run]"]),
])
def test_unknown_sections_and_nested_tables_are_named(text, words):
    msg = _error(text=text)
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("key, typ", NUMERIC)
def test_a_string_never_passes_as_a_number(key, typ):
    msg = _error(_data(key, "1"))
    assert key in msg and "'1'" in msg
    assert ("integer" if typ is int else "number") in msg


@pytest.mark.parametrize("key, typ", NUMERIC)
def test_a_bool_never_passes_as_a_number(key, typ):
    for b in (True, False):
        msg = _error(_data(key, b))
        assert key in msg and "true/false is not a number" in msg


@pytest.mark.parametrize("key, typ", [kt for kt in NUMERIC if kt[1] is int])
def test_integer_keys_reject_floats(key, typ):
    msg = _error(_data(key, 5.0))
    assert key in msg and "5.0" in msg and "integer" in msg


@pytest.mark.parametrize("key, typ", [kt for kt in NUMERIC if kt[1] is float])
def test_float_keys_reject_nan_and_inf(key, typ):
    for v in (math.nan, math.inf, -math.inf):
        msg = _error(_data(key, v))
        assert key in msg and "finite" in msg


def test_non_finite_in_toml_text_and_in_lists():
    assert "hysteresis.theta_a_deg = nan" in _error(text="[hysteresis]\ntheta_a_deg = nan")
    assert "output.pdf_times[1] = inf" in _error(text="[output]\npdf_times = [0.1, inf]")
    assert "sweep.r_pol[0]" in _error(text="[sweep]\nr_pol = [nan]")


def test_float_keys_accept_integers():
    cfg = config_from_toml("[integrator]\nt_end = 3\n[output]\npdf_times = [0, 1]\n[prepare]\ngamma = 2")
    assert cfg.integrator.t_end == 3.0 and isinstance(cfg.integrator.t_end, float)
    assert cfg.output.pdf_times == (0.0, 1.0) and all(isinstance(t, float) for t in cfg.output.pdf_times)
    assert cfg.prepare.gamma == 2.0


@pytest.mark.parametrize("key, choices", list(CHOICES.items()))
def test_choices_accept_each_and_name_them_when_wrong(key, choices):
    for c in choices:
        data = _data(key, c)
        if key == "liquid.distribution" and c == "bed":
            data["network"] = {"source": "bed", "path": "b.nc"}
        assert config_to_dict(config_from_dict(data))[key.split(".")[0]][key.split(".")[1]] == c
    msg = _error(_data(key, "nope"))
    assert key in msg and "'nope'" in msg
    for c in choices:
        assert repr(c) in msg
    assert key in _error(_data(key, 1))


@pytest.mark.parametrize("key", ["network.path", "output.path", "output.checkpoint", "integrator.name"])
def test_string_keys_reject_numbers(key):
    assert key in _error(_data(key, 3)) and "string" in _error(_data(key, 3))


def test_bool_keys_reject_integers_and_strings():
    for key in ("output.save_state", "runtime.progress"):
        for v in (1, 0, "true"):
            msg = _error(_data(key, v))
            assert key in msg and "true or false" in msg


def test_sections_must_be_tables_and_lists_must_be_lists():
    assert "network = 3 must be a table" in _error({"network": 3})
    assert "output.pdf_times" in _error(text="[output]\npdf_times = 0.5") and "list" in \
        _error(text="[output]\npdf_times = 0.5")
    assert "sweep.models" in _error({"sweep": {"models": "network"}})
    assert "table of sections" in _error([1, 2])


# ---------------------------------------------------------------------------
# ranges at both edges
# ---------------------------------------------------------------------------

def _beyond(x, typ, direction):
    if typ is int:
        return x + direction
    if x == 0:
        return direction * 1e-9
    return x * (1 + direction * 1e-9) if x > 0 else x * (1 - direction * 1e-9)


@pytest.mark.parametrize("key, typ, lo, hi, lo_open, hi_open, comp", RANGES, ids=[r[0] for r in RANGES])
def test_ranges_at_both_edges(key, typ, lo, hi, lo_open, hi_open, comp):
    section, name = key.split(".")

    def value_of(v):
        return config_to_dict(config_from_dict(_data(key, v, comp)))[section][name]

    for edge, is_open, inward, outward in ((lo, lo_open, 1, -1), (hi, hi_open, -1, 1)):
        if is_open:
            msg = _error(_data(key, edge, comp))
            inside = math.nextafter(edge, inward * math.inf)
            assert value_of(inside) == inside
        else:
            assert value_of(edge) == edge
            msg = _error(_data(key, _beyond(edge, typ, outward), comp))
        assert key in msg and "outside the allowed range" in msg, msg
        # the message states the range with its brackets
        lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
        assert lb in msg and rb in msg, msg


def test_range_message_example_from_the_brief():
    msg = _error(text="[hysteresis]\ntheta_a_deg = 95.0")
    assert msg == "hysteresis.theta_a_deg = 95.0 is outside the allowed range [0, 85] deg"


def test_list_item_ranges():
    assert "output.pdf_times[1] = -0.5" in _error({"output": {"pdf_times": [0.0, -0.5]}})
    assert "sweep.r_pol[0] = 0.0" in _error({"sweep": {"r_pol": [0.0]}})
    assert config_from_dict({"sweep": {"r_pol": [1.0, 1e-9]}}).sweep.r_pol == (1.0, 1e-9)
    assert "sweep.r_pol[1] = 1.1" in _error({"sweep": {"r_pol": [1.0, 1.1]}})
    assert "sweep.dtheta_deg[0] = -1.0" in _error({"sweep": {"dtheta_deg": [-1.0]}})
    assert "sweep.models[1] = 'nw'" in _error({"sweep": {"models": ["network", "nw"]}})
    assert "sweep.agitation[0].gamma = 101.0" in _error({"sweep": {"agitation": [{"gamma": 101.0}]}})
    assert "sweep.agitation[0].gamma = '1.5'" in _error({"sweep": {"agitation": [{"gamma": "1.5"}]}})
    assert "sweep.agitation[1].cycles = 5.0" in _error({"sweep": {"agitation": [{}, {"cycles": 5.0}]}})
    assert "sweep.r_pol[0] = true" in _error({"sweep": {"r_pol": [True]}})


def test_lattice_size_limit_keeps_bridges_below_2_to_31():
    # bridges are int32-indexed (network.core): 3 L^3 must stay below 2^31
    assert 3 * 894 ** 3 < 2 ** 31 < 3 * 895 ** 3
    assert config_from_dict({"network": {"L": 894}}).network.n_bridges < 2 ** 31
    assert "[3, 894]" in _error({"network": {"L": 895}})
    assert "network.L = 2000" in _error({"network": {"L": 2000}})


# ---------------------------------------------------------------------------
# cross-checks
# ---------------------------------------------------------------------------

def test_theta_r_above_theta_a_is_an_error_naming_both():
    msg = _error(text="[hysteresis]\ntheta_r_deg = 30\ntheta_a_deg = 20")
    assert "theta_a_deg = 20.0" in msg and "theta_r_deg = 30.0" in msg
    assert config_from_toml("[hysteresis]\ntheta_r_deg = 20\ntheta_a_deg = 20").hysteresis.dtheta_deg == 0.0


@pytest.mark.parametrize("source", ["packing", "bed"])
def test_file_sources_need_a_path(source):
    msg = _error({"network": {"source": source}})
    assert "network.path" in msg and repr(source) in msg
    assert config_from_dict({"network": {"source": source, "path": "p"}}).network.path == "p"


def test_lattice_ignores_path_and_prepare_needs_none():
    assert config_from_dict({"network": {"source": "lattice", "path": "unused.csv"}}).network.L == 20
    assert config_from_dict({"network": {"source": "prepare"}}).network.n_bridges is None


def test_bed_distribution_only_with_bed_or_prepare():
    msg = _error({"liquid": {"distribution": "bed"}})
    assert "liquid.distribution" in msg and "network.source" in msg and "'lattice'" in msg
    msg = _error({"liquid": {"distribution": "bed"}, "network": {"source": "packing", "path": "p.csv"}})
    assert "'packing'" in msg
    for src in ("bed", "prepare"):
        cfg = config_from_dict({"liquid": {"distribution": "bed"}, "network": {"source": src, "path": "b.nc"}})
        assert cfg.liquid.distribution == "bed"


def test_pdf_times_at_most_t_end_but_t_first_may_exceed_it():
    msg = _error({"integrator": {"t_end": 1.0}, "output": {"pdf_times": [0.5, 2.0]}})
    assert "output.pdf_times[1] = 2.0" in msg and "t_end" in msg
    assert config_from_dict({"integrator": {"t_end": 1.0}, "output": {"pdf_times": [0.0, 1.0]}})
    assert config_from_dict({"integrator": {"t_end": 1.0}, "output": {"t_first": 5.0}}).output.t_first == 5.0


def test_checkpoint_every_without_checkpoint_is_no_error():
    assert config_from_dict({"output": {"checkpoint_every": 5.0}}).output.checkpoint == ""


def test_sweep_dtheta_limited_by_theta_r():
    msg = _error({"hysteresis": {"theta_r_deg": 10.0}, "sweep": {"dtheta_deg": [5.0, 80.0]}})
    assert "sweep.dtheta_deg[1] = 80.0" in msg and "75" in msg
    assert config_from_dict({"hysteresis": {"theta_r_deg": 10.0}, "sweep": {"dtheta_deg": [75.0]}})


def test_prepare_wall_step_check_like_prepare_config():
    from pendular.errors import DomainError
    from pendular.particles.prepare import PrepareConfig

    bad = {"gamma": 10.0, "frequency_hz": 50.0, "steps_per_cycle": 200}
    with pytest.raises(DomainError):
        PrepareConfig(**bad)
    msg = _error({"prepare": bad})
    assert "prepare.steps_per_cycle = 200" in msg and "224" in msg
    ok = {**bad, "steps_per_cycle": 225}
    assert config_from_dict({"prepare": ok}).prepare.to_prepare_config() == PrepareConfig(**ok)
    assert config_from_dict({"prepare": {**bad, "cycles": 0}})  # no agitation, no wall
    msg = _error({"sweep": {"agitation": [{}, {"gamma": 10.0}]}})
    assert "sweep.agitation[1].steps_per_cycle" in msg


def test_integrator_name_checked_against_registry():
    msg = _error(text='[integrator]\nname = "rk99"', integrators=["euler", "rkc", "bdf"])
    assert "integrator.name = 'rk99'" in msg and "'bdf'" in msg and "'euler'" in msg
    assert config_from_toml('[integrator]\nname = "bdf"', integrators=["euler", "rkc", "bdf"])
    # no registry given: the default names
    assert "'rkc'" in _error(text='[integrator]\nname = "bdf"')
    assert config_from_toml('[integrator]\nname = "euler"').integrator.name == "euler"
    with pytest.raises(ConfigError, match="not a registered"):
        config_from_toml('[integrator]\nname = "rkc"', integrators=["euler"])


def test_several_problems_still_one_line():
    msg = _error({"runtime": {"threads": 0, "seed": -1}, "network": {"L": 1}})
    assert "network.L = 1" in msg and "2 more" in msg and "runtime.seed" in msg


# ---------------------------------------------------------------------------
# files: syntax, depth, binary, unreadable
# ---------------------------------------------------------------------------

def test_bad_toml_syntax_names_the_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[network\nL=3")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(p) in str(exc.value) and "not valid TOML" in str(exc.value) and "\n" not in str(exc.value)


def test_value_errors_from_a_file_name_the_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[hysteresis]\ntheta_a_deg = 95.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(exc.value) == f"{p}: hysteresis.theta_a_deg = 95.0 is outside the allowed range [0, 85] deg"


@pytest.mark.parametrize("text", [
    "x = " + "[" * 5000 + "]" * 5000,
    "x = " + "{a = " * 5000 + "1" + "}" * 5000,
    "[output]\npdf_times = " + "[" * 5000 + "]" * 5000,
])
def test_deeply_nested_toml_is_one_line_naming_the_file(tmp_path, text):
    p = tmp_path / "deep.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg and len(msg) < 500


def test_moderately_nested_value_is_a_type_error_not_a_crash():
    msg = _error(text="[output]\npdf_times = " + "[" * 50 + "]" * 50)
    assert "output.pdf_times[0]" in msg and len(msg) < 400


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", b"\xff\xfe[\x00n\x00",
                                     b"[network]\nL = 3\x00\x00"])
def test_binary_file_is_one_line_naming_the_file(tmp_path, content):
    p = tmp_path / "image.toml"
    p.write_bytes(content)
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_load_config_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(GOOD)
    assert load_config(p) == config_from_toml(GOOD)
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path)


# ---------------------------------------------------------------------------
# paths
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["output.path", "output.checkpoint", "network.path"])
def test_too_long_paths_are_errors(key):
    msg = _error(_data(key, "a" * 5000))
    assert key in msg and "too long" in msg and len(msg) < 300
    msg = _error(_data(key, "dir/" + "b" * 300 + ".nc"))
    assert key in msg and "too long" in msg
    msg = _error(_data(key, "d/" * 2500 + "x.nc"))  # short components, 5004 characters in all
    assert key in msg and "too long" in msg and "5004" in msg
    assert config_from_dict(_data(key, "d/" * 100 + "c" * 255))
    assert config_from_dict(_data(key, "d/" * 2046 + "abcd"))  # 4096 characters


def test_empty_output_path_is_an_error():
    assert "output.path" in _error({"output": {"path": ""}})


def test_output_path_writability(tmp_path):
    assert check_output_writable(tmp_path / "ok.nc") == tmp_path / "ok.nc"
    assert not list(tmp_path.iterdir())  # the probe is removed
    with pytest.raises(ConfigError, match="does not exist"):
        check_output_writable(tmp_path / "nodir" / "x.nc")
    with pytest.raises(ConfigError, match="directory"):
        check_output_writable(tmp_path)
    with pytest.raises(ConfigError, match="output.checkpoint") as exc:
        check_output_writable(tmp_path / ("x" * 5000), "output.checkpoint")
    assert "too long" in str(exc.value) and len(str(exc.value)) < 300
    with pytest.raises(ConfigError, match="too long"):
        check_output_writable(tmp_path / ("y" * 300 + ".nc"), key="output.path")
    if os.geteuid() != 0:  # root ignores permissions
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(ConfigError, match="cannot be written"):
                check_output_writable(ro / "x.nc")
        finally:
            ro.chmod(0o700)


# ---------------------------------------------------------------------------
# flat options (CLI)
# ---------------------------------------------------------------------------

OPTIONS = [  # option, value, dotted key, stored value
    ("L", 8, "network.L", 8),
    ("length_unit", 2.0, "network.length_unit", 2.0),
    ("overlap_tolerance", 0.1, "network.overlap_tolerance", 0.1),
    ("bridge_gap", 0.02, "network.bridge_gap", 0.02),
    ("mean_volume", 0.05, "liquid.mean_volume", 0.05),
    ("theta_r", 3, "hysteresis.theta_r_deg", 3.0),
    ("theta_a", 25, "hysteresis.theta_a_deg", 25.0),
    ("model", "meanfield", "transport.model", "meanfield"),
    ("conductance", 3.0, "transport.conductance", 3.0),
    ("table", "fine", "table.preset", "fine"),
    ("integrator", "euler", "integrator.name", "euler"),
    ("rtol", 1e-6, "integrator.rtol", 1e-6),
    ("t_end", 2.0, "integrator.t_end", 2.0),
    ("rupture", "willett", "events.rupture", "willett"),
    ("out", "o.nc", "output.path", "o.nc"),
    ("n_times", 9, "output.n_times", 9),
    ("checkpoint", "ck.nc", "output.checkpoint", "ck.nc"),
    ("checkpoint_every", 10.0, "output.checkpoint_every", 10.0),
    ("save_state", True, "output.save_state", True),
    ("threads", 4, "runtime.threads", 4),
    ("backend", "numpy", "runtime.backend", "numpy"),
    ("progress", False, "runtime.progress", False),
    ("seed", 3, "runtime.seed", 3),
    ("packing", "p.csv", "network.path", "p.csv"),
    ("bed", "b.nc", "network.path", "b.nc"),
]


@pytest.mark.parametrize("opt, value, key, stored", OPTIONS, ids=[o[0] for o in OPTIONS])
def test_each_option_maps_to_its_key(opt, value, key, stored):
    assert OPTION_KEYS[opt] == key
    section, name = key.split(".")
    cfg = config_from_options(**{opt: value})
    assert config_to_dict(cfg)[section][name] == stored
    # nothing else changed
    d, base = config_to_dict(cfg), config_to_dict(RunConfig())
    changed = {(s, k) for s in d for k in d[s] if d[s][k] != base[s][k]}
    expect = {(section, name)} | ({("network", "source")} if opt in ("packing", "bed") else set())
    assert changed == expect


def test_distribution_option_goes_with_a_bed():
    # --bed without --mean-volume runs on the bed's own volumes (the CLI sets distribution = "bed")
    cfg = config_from_options(bed="b.nc", distribution="bed")
    assert cfg.liquid.distribution == "bed" and cfg.network.source == "bed"
    with pytest.raises(ConfigError, match="distribution"):
        config_from_options(distribution="bed")          # the lattice has no bed volumes


def test_option_list_is_complete():
    assert set(OPTION_KEYS) == {o[0] for o in OPTIONS} | {"distribution"}


def test_packing_and_bed_options_set_the_source():
    assert config_from_options(packing="p.csv").network.source == "packing"
    assert config_from_options(bed="b.nc").network.source == "bed"
    with pytest.raises(ConfigError, match="packing and bed"):
        config_from_options(packing="p.csv", bed="b.nc")


def test_options_override_keep_and_reject_unknown():
    cfg = config_from_options(L=8, theta_r=0, theta_a=25, model="meanfield", t_end=2.0, seed=3)
    assert (cfg.network.L, cfg.hysteresis.theta_a_deg, cfg.transport.model) == (8, 25.0, "meanfield")
    cfg2 = replace_options(cfg, L=None, seed=4)  # None keeps the value
    assert cfg2.network.L == 8 and cfg2.runtime.seed == 4 and cfg2.transport.model == "meanfield"
    assert replace_options(cfg) == cfg
    with pytest.raises(ConfigError, match="unknown option Lz"):
        config_from_options(Lz=3)
    assert "network.L = -5" in _error_of(lambda: config_from_options(L=-5))
    assert "hysteresis.theta_a_deg = '20'" in _error_of(lambda: config_from_options(theta_a="20"))
    with pytest.raises(ConfigError, match="registered"):
        replace_options(cfg, integrator="bdf", integrators=["euler", "rkc"])
    assert replace_options(cfg, integrator="bdf", integrators=["bdf"]).integrator.name == "bdf"


def _error_of(fn) -> str:
    with pytest.raises(ConfigError) as exc:
        fn()
    assert "\n" not in str(exc.value)
    return str(exc.value)


def test_replace_sections():
    cfg = replace_sections(RunConfig(), prepare={"n_beads": 100, "cycles": None}, sweep={"r_pol": (0.5,)})
    assert cfg.prepare.n_beads == 100 and cfg.prepare.cycles == 20 and cfg.sweep.r_pol == (0.5,)
    with pytest.raises(ConfigError, match="unknown section"):
        replace_sections(RunConfig(), run={"t_end": 1.0})


# ---------------------------------------------------------------------------
# experiments
# ---------------------------------------------------------------------------

def test_load_experiment(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text('[network]\nsource = "prepare"\n[prepare]\nn_beads = 400\n[sweep]\ndtheta_deg = [25.0]\n'
                 'models = ["network"]\n')
    cfg = load_experiment(p, prepare={"n_beads": 50, "cycles": None}, sweep={"r_pol": [0.6]})
    assert cfg.prepare.n_beads == 50 and cfg.sweep.dtheta_deg == (25.0,) and cfg.sweep.r_pol == (0.6,)
    q = tmp_path / "nosweep.toml"
    q.write_text('[network]\nsource = "prepare"\n')
    assert load_experiment(q).sweep.models == ("network", "meanfield")  # sweep defaults
    q.write_text('[network]\nsource = "lattice"\n')
    with pytest.raises(ConfigError, match="prepare"):
        load_experiment(q)
    with pytest.raises(ConfigError) as exc:
        load_experiment(p, prepare={"n_beads": 0})
    assert str(p) in str(exc.value) and "prepare.n_beads = 0" in str(exc.value)


EXPERIMENTS = sorted((Path(__file__).resolve().parents[2] / "experiments").glob("*/config.toml"))


@pytest.mark.parametrize("path", EXPERIMENTS, ids=[p.parent.name for p in EXPERIMENTS])
def test_experiment_configs_follow_the_schema(path):
    cfg = load_config(path)
    if cfg.network.source == "prepare":
        assert load_experiment(path).sweep is not None
    assert config_from_toml(config_to_toml(cfg)) == cfg


# ---------------------------------------------------------------------------
# generated documentation
# ---------------------------------------------------------------------------

def test_schema_markdown_documents_every_key():
    md = schema_markdown()
    for section, keys in KEYS.items():
        assert f"## [{section}]" in md
        part = md.split(f"## [{section}]")[1].split("\n## ")[0]
        for k in keys:
            row = [ln for ln in part.splitlines() if ln.startswith(f"| `{k}` |")]
            assert len(row) == 1, (section, k)
            cells = [c.strip() for c in row[0].strip("|").split("|")]
            assert len(cells) == 5 and all(cells[1:3]) and cells[4], row  # type, default, description
    assert "[0, 85] deg" in md and "(0, 1] R0^3" in md and '"lattice", "packing", "bed", "prepare"' in md
    assert "`2500`" in md and "`\"run.nc\"`" in md
