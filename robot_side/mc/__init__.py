"""The domain-independent Model Plus Correction (M+C) core (thesis chapter 3).

- :mod:`.model`: the ``Model`` protocol, pi_model(z) -> a.
- :mod:`.correction`: the ``CorrectionPolicy`` protocol, pi_corr(z) -> a or ``None`` ("no
  opinion"), and the versioned policy file (``save_policy`` / ``load_policy``).
- :mod:`.reuse`: f_reuse(z, a_model, a_corr) -> a: additive, substitution, and gated reuse
  (every N-th tick, anomaly-gated).
- :mod:`.demonstrations`: the append-only, persisted, stamped demonstration database.
- :mod:`.generalisers`: the thesis's generalisers, each a ``CorrectionPolicy``: normal fits per
  sensor bin, locally weighted regression (Gaussian kernel over a Mahalanobis distance),
  most-similar-state lookup with a threshold, and a hand-tuned linear coupling C = A X + B.
- :mod:`.multires`: Multi-Resolution M+C: ``Resolution`` (f_state, f_action, model,
  corrections, elaborations) and the ``Arbitrator`` of thesis figure 3.4.

Nothing here knows about walking, balls or obstacles: a domain names its state and action
components (``state_names`` / ``action_names``) and interprets them itself.
"""

from robot_side.mc.correction import (
    POLICY_FORMAT,
    POLICY_KINDS,
    POLICY_VERSION,
    CorrectionPolicy,
    PolicyFileError,
    load_policy,
    read_policy_meta,
    save_policy,
)
from robot_side.mc.demonstrations import (
    CORRECT,
    ELABORATE,
    DemonstrationDatabase,
    DemonstrationFileError,
    DemonstrationSet,
)
from robot_side.mc.generalisers import (
    LinearCoupling,
    LocallyWeightedRegression,
    MostSimilarState,
    NormalFitPerBin,
)
from robot_side.mc.model import FunctionModel, Model
from robot_side.mc.multires import (
    Arbitrator,
    Decision,
    Resolution,
    policies_from_database,
    record_correct,
    record_elaborate,
)
from robot_side.mc.reuse import (
    AdditiveReuse,
    AnomalyGate,
    EveryNthTick,
    Reuse,
    ReuseContext,
    Reused,
    SubstitutionReuse,
)

__all__ = [
    "CORRECT",
    "ELABORATE",
    "POLICY_FORMAT",
    "POLICY_KINDS",
    "POLICY_VERSION",
    "AdditiveReuse",
    "AnomalyGate",
    "Arbitrator",
    "CorrectionPolicy",
    "Decision",
    "DemonstrationDatabase",
    "DemonstrationFileError",
    "DemonstrationSet",
    "EveryNthTick",
    "FunctionModel",
    "LinearCoupling",
    "LocallyWeightedRegression",
    "Model",
    "MostSimilarState",
    "NormalFitPerBin",
    "PolicyFileError",
    "Resolution",
    "Reuse",
    "ReuseContext",
    "Reused",
    "SubstitutionReuse",
    "load_policy",
    "policies_from_database",
    "read_policy_meta",
    "record_correct",
    "record_elaborate",
    "save_policy",
]
