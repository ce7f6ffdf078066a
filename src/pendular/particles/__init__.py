"""Contact Dynamics of frictional spheres and the shaken wet bed of set-up A.

Public API:
- :class:`~pendular.particles.dynamics.Beads`, ``Box``, ``WallMotion``, ``CDParams``,
  ``CDSystem``, :func:`~pendular.particles.dynamics.step` (one Moreau-Jean step)
- :func:`~pendular.particles.contacts.detect_contacts` (cell lists)
- :func:`~pendular.particles.deposit.random_radii`, ``random_deposit``
- :class:`~pendular.particles.liquid.Liquid` (bridge formation/rupture bookkeeping)
- :class:`~pendular.particles.prepare.PrepareConfig`, ``PreparedBed``, :func:`prepare`
"""

from pendular.particles.contacts import Contacts, detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem, StepInfo, WallMotion, step
from pendular.particles.liquid import Liquid, willett_gap
from pendular.particles.prepare import PrepareConfig, PreparedBed, prepare, settle

__all__ = ["Beads", "Box", "CDParams", "CDSystem", "Contacts", "Liquid", "PrepareConfig", "PreparedBed",
           "StepInfo", "WallMotion", "detect_contacts", "prepare", "random_deposit", "random_radii",
           "settle", "step", "willett_gap"]
