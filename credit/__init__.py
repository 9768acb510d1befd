"""Credit assignment: dividing one global reward among active modules (pure numpy)."""
from credit.rules import (ConstantBeta, CreditRule, Naive, Oracle, RecursiveVariance,
                          VarianceWeighted, check_convergence, converges, forgetting_factor)

LEARNER_NAMES = ("beta=<float>", "variance", "oracle", "naive")


def make_rule(name: str, *, expected_on_steps: float = 62.5) -> CreditRule:
    """Build a rule from its learner name: ``beta=0.1``, ``variance``, ``oracle``, ``naive``.

    ``expected_on_steps`` sets the forgetting factor of ``variance`` (footnote 4).
    Raises ``ValueError`` naming the bad name and the allowed ones.
    """
    name = name.strip()
    if name.startswith("beta="):
        text = name[len("beta="):]
        try:
            beta = float(text)
        except ValueError:
            raise ValueError(f"learner {name!r}: beta must be a number, got {text!r}") from None
        if not beta > 0:
            raise ValueError(f"learner {name!r}: beta must be > 0")
        return ConstantBeta(beta=beta)
    if name == "variance":
        return VarianceWeighted(expected_on_steps=expected_on_steps)
    if name == "oracle":
        return Oracle()
    if name == "naive":
        return Naive()
    raise ValueError(f"unknown learner {name!r}; allowed: {', '.join(LEARNER_NAMES)}")


__all__ = ["ConstantBeta", "CreditRule", "Naive", "Oracle", "RecursiveVariance",
           "VarianceWeighted", "check_convergence", "converges", "forgetting_factor",
           "make_rule", "LEARNER_NAMES"]
