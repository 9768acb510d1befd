"""Credit assignment: dividing one global reward among active modules (pure numpy)."""
from credit.rules import (ConstantBeta, CreditRule, Naive, Oracle, RecursiveVariance,
                          VarianceWeighted, check_convergence, converges, forgetting_factor)


def _beta(name: str, text: str, expected_on_steps: float) -> CreditRule:
    del expected_on_steps
    try:
        beta = float(text)
    except ValueError:
        raise ValueError(f"learner {name!r}: beta must be a number, got {text!r}") from None
    if not beta > 0:
        raise ValueError(f"learner {name!r}: beta must be > 0")
    return ConstantBeta(beta=beta)


RULES = {
    "beta": _beta,
    "variance": lambda name, arg, v: VarianceWeighted(expected_on_steps=v),
    "oracle": lambda name, arg, v: Oracle(),
    "naive": lambda name, arg, v: Naive(),
}
"""Credit-rule registry: learner name (before any ``=``) -> factory(name, argument,
expected_on_steps). ``beta`` takes its argument (``beta=0.1``); the others take none."""
LEARNER_NAMES = ("beta=<float>", "variance", "oracle", "naive")
"""The learner names as a user writes them (for help texts and errors)."""


def make_rule(name: str, *, expected_on_steps: float | tuple[float, ...] = 62.5) -> CreditRule:
    """Build a rule from its learner name: ``beta=0.1`` (Eq. 15), ``variance`` (Eq. 18),
    ``oracle``, ``naive``.

    ``expected_on_steps`` sets the forgetting factor of ``variance`` (footnote 4): one
    number, or one per module.
    Raises ``ValueError`` naming the bad name and the allowed ones.
    """
    name = name.strip()
    key, eq, arg = name.partition("=")
    factory = RULES.get(key)
    if factory is None or bool(eq) != (key == "beta"):
        raise ValueError(f"unknown learner {name!r}; allowed: {', '.join(LEARNER_NAMES)}")
    return factory(name, arg, expected_on_steps)


__all__ = ["ConstantBeta", "CreditRule", "Naive", "Oracle", "RecursiveVariance",
           "VarianceWeighted", "check_convergence", "converges", "forgetting_factor",
           "make_rule", "LEARNER_NAMES", "RULES"]
