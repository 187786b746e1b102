"""Linear time-invariant utilities shared by the stages: norms (:mod:`.norms`), modal realizations
(:mod:`.modal`), exact zero-order-hold discretization (:mod:`.zoh`), and feedback loops: LFTs, closed-loop norms, margins (:mod:`.loops`)."""
from .norms import hinf_norm, sigma_max

__all__ = ["hinf_norm", "sigma_max"]
