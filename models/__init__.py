"""bilatune.models: the physics and analysis of the paper's FP and DFF couplings (SI units).

Bolopion, Cagneau, Haliyo, Régnier, "Analysis of stability and transparency for nanoscale force
feedback in bilateral coupling", J. Micro-Nano Mech. 4:145-158 (2009). No solver, no HTTP.
"""

from . import dff
from ._validate import ValidationError
from .dff import *  # noqa: F403  (its public names are dff.__all__, listed once there)
from .environment import PAPER_CONTACT, Contact, equivalent_stiffness, hertz_stiffness
from .fp import (
    FPBounds,
    admittance,
    bfp_max,
    bfp_min,
    first_failure,
    first_failure_normalized,
    fp_bounds,
    gn_limit,
    gn_limit_normalized,
    kfp_max,
    llewellyn,
    llewellyn_normalized,
)
from .llewellyn_poly import (
    LlewellynCertificate,
    LlewellynCertificates,
    LlewellynPolynomials,
    llewellyn_certificate,
    llewellyn_certificates,
    llewellyn_coefficients,
    llewellyn_minima,
    llewellyn_minima_batch,
    llewellyn_polynomials,
    llewellyn_polynomials_normalized,
)
from .plant import (
    MAX_DELAY,
    PAPER_PLANT,
    TRANSMISSION_DELAY,
    Plant,
    pi_controller_z,
    resolve_plant,
)
from .scaling import ScalingIndicators, scale_factors, scaling_indicators
from .transparency import (
    TransparencyApprox,
    approx_dff,
    approx_fp,
    z_env,
    z_ideal,
    zop_dff,
    zop_fp,
)
from .uncertainty import Uncertainty

# The package's explicit re-exports (mypy and the docs read this list); dff's are its own.
__all__ = [
    "MAX_DELAY",
    "PAPER_CONTACT",
    "PAPER_PLANT",
    "TRANSMISSION_DELAY",
    "Contact",
    "FPBounds",
    "LlewellynCertificate",
    "LlewellynCertificates",
    "LlewellynPolynomials",
    "Plant",
    "ScalingIndicators",
    "TransparencyApprox",
    "Uncertainty",
    "ValidationError",
    "admittance",
    "approx_dff",
    "approx_fp",
    "bfp_max",
    "bfp_min",
    "equivalent_stiffness",
    "first_failure",
    "first_failure_normalized",
    "fp_bounds",
    "gn_limit",
    "gn_limit_normalized",
    "hertz_stiffness",
    "kfp_max",
    "llewellyn",
    "llewellyn_certificate",
    "llewellyn_certificates",
    "llewellyn_coefficients",
    "llewellyn_minima",
    "llewellyn_minima_batch",
    "llewellyn_normalized",
    "llewellyn_polynomials",
    "llewellyn_polynomials_normalized",
    "pi_controller_z",
    "resolve_plant",
    "scale_factors",
    "scaling_indicators",
    "z_env",
    "z_ideal",
    "zop_dff",
    "zop_fp",
]
__all__ += dff.__all__
