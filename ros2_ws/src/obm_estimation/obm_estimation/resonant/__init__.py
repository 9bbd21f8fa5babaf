"""Adaptive multi-resonator Kalman filter for the base angle from a rate gyro (``method: resonant``).

The roll is modelled as a sum of damped oscillators on a fixed logarithmic frequency grid plus a
random-walk gyro bias; the model is identified online from the gyro's periodogram and a bank of
Kalman filters that forget at different rates is combined by likelihood. The method stands beside
the monograph's ``proposed`` one (OBM_SPEC §10; docs/estimation.md compares them).

=========== ==========================================================================================
module      holds
=========== ==========================================================================================
config      :class:`ResonantConfig` (the scenario's estimator block, grid and member rules)
model       resonator model, Van Loan discretisation, rate spectrum basis, stationary covariance
spectrum    non-negative (IRLS/NNLS) fit of the model spectrum to a periodogram
tracker     :class:`SpectrumTracker`: running periodogram, its fits, frequency tracker ω̂
kalman      Kalman kernel on the block-diagonal model, :class:`ResonantKF` (one bank member)
bank        bank kernel: every member's step and the likelihood-weighted combination
estimator   :class:`ResonantEstimator` (streaming ``push``/``run``), :class:`ResonantOutput`
=========== ==========================================================================================
"""
from .config import ResonantConfig
from .estimator import RESONANT_STATUSES, ResonantEstimator, ResonantOutput
from .kalman import ResonantKF
from .model import rate_psd_basis, resonator_blocks, stationary_cov
from .spectrum import nnls_normal
from .tracker import SpectrumTracker

__all__ = ["ResonantConfig", "ResonantEstimator", "ResonantOutput", "RESONANT_STATUSES", "ResonantKF",
           "SpectrumTracker", "resonator_blocks", "rate_psd_basis", "stationary_cov", "nnls_normal"]
