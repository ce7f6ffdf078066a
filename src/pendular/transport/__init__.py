"""pendular.transport: bridge-volume dynamics (right-hand sides, integrators, run loop)."""

from pendular.transport.bench import bench, time_to_solution
from pendular.transport.diffusion import EffectiveDiffusion, effective_diffusion
from pendular.transport.integrators import INTEGRATORS, TransportProblem, get_integrator, register
from pendular.transport.simulate import simulate
from pendular.transport.state import IntegrationError, TransportParams, TransportState, initial_state

__all__ = ["bench", "time_to_solution", "effective_diffusion", "EffectiveDiffusion", "INTEGRATORS", "TransportProblem", "get_integrator", "register", "simulate",
           "IntegrationError", "TransportParams", "TransportState", "initial_state"]
