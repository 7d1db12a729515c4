"""Walking an estimator tree: a search, a modulator, a pipeline and what each one wraps."""

from sklearn.pipeline import Pipeline


def nested_estimators(estimator):
    """Yield ``estimator`` and every estimator inside it, outermost first.

    A search leads to its ``best_estimator_`` (unfitted or without refit: its
    ``estimator``), a meta-estimator to its fitted ``estimator_`` (else its ``estimator``),
    a pipeline to its steps in order (``None`` and ``"passthrough"`` skipped).
    """
    yield estimator
    for name in ("best_estimator_", "estimator_", "estimator"):
        child = getattr(estimator, name, None)
        if hasattr(child, "fit"):
            yield from nested_estimators(child)
            return
    if isinstance(estimator, Pipeline):
        for _, step in estimator.steps:
            if step is not None and step != "passthrough":
                yield from nested_estimators(step)


def find_estimator(estimator, predicate):
    """The outermost estimator of the tree for which ``predicate`` holds, or None."""
    return next((found for found in nested_estimators(estimator) if predicate(found)), None)


def grid_settings(estimator):
    """``(target_recall, lengths)`` of a modulator, or of the one a search or pipeline wraps."""
    found = find_estimator(
        estimator, lambda e: hasattr(e, "target_recall") and hasattr(e, "lengths")
    )
    if found is None:
        raise TypeError(
            f"{type(estimator).__name__} has no target_recall and lengths, and wraps no "
            "estimator that has them: use a SeqLengthModulator or a FixedSeqLength, or a "
            "search or pipeline around one"
        )
    return found.target_recall, found.lengths
