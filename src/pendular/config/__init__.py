"""Run configurations: one strict schema (pydantic v2) for every set-up, read from and written to TOML.

A configuration is a frozen :class:`RunConfig` of sections ``[network]``,
``[liquid]``, ``[hysteresis]``, ``[transport]``, ``[table]``, ``[integrator]``,
``[events]``, ``[output]``, ``[runtime]``, ``[prepare]`` and the optional
``[sweep]`` (see :func:`schema_markdown` for every key). Every problem is one
:class:`pendular.errors.ConfigError` line naming the key, the value and what
is allowed. Angles are degrees only in ``*_deg`` keys; the models give radians
(``cfg.hysteresis.theta_r``).

Example::

    [network]
    source = "lattice"
    L = 40
    [hysteresis]
    theta_r_deg = 7.0
    theta_a_deg = 32.0
    [integrator]
    t_end = 1.0
    [output]
    path = "run.nc"

Importing this package needs pydantic and tomli-w only (no numpy, no numba).
"""

from pendular.config.docs import schema_markdown
from pendular.config.schema import (DEFAULT_INTEGRATORS, SECTIONS, AgitationOverride, EventsConfig,
                                    HysteresisConfig, IntegratorConfig, LiquidConfig, NetworkConfig, OutputConfig,
                                    PrepareSection, RunConfig, RuntimeConfig, SweepConfig, TableConfig,
                                    TransportConfig)
from pendular.config.toml import (OPTION_KEYS, OPTION_SETS, check_integrator, check_output_writable,
                                  config_from_dict, config_from_options, config_from_toml, config_to_dict,
                                  config_to_toml, load_config, load_experiment, replace_options, replace_sections)

#: Old name of :func:`schema_markdown`.
describe_keys = schema_markdown

__all__ = [
    "RunConfig", "NetworkConfig", "LiquidConfig", "HysteresisConfig", "TransportConfig", "TableConfig",
    "IntegratorConfig", "EventsConfig", "OutputConfig", "RuntimeConfig", "PrepareSection", "SweepConfig",
    "AgitationOverride", "SECTIONS", "DEFAULT_INTEGRATORS", "OPTION_KEYS", "OPTION_SETS",
    "load_config", "config_from_toml", "config_from_dict", "config_to_dict", "config_to_toml",
    "config_from_options", "replace_options", "replace_sections", "load_experiment", "check_integrator",
    "check_output_writable", "schema_markdown", "describe_keys",
]
