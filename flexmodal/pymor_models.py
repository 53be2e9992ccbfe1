r"""pyMOR's I/O models from flexmodal's matrices; the one place that imports pyMOR (optional:
``pip install flexmodal[pymor]``).

:meth:`SecondOrderSystem.to_pymor <flexmodal.system.SecondOrderSystem.to_pymor>` gives a
``pymor.models.iosys.SecondOrderModel``

.. math::  M\ddot q + E\dot q + Kq = Bu, \qquad y = C_p q + C_v\dot q + Du,

and :meth:`FirstOrderSystem.to_pymor <flexmodal.system.FirstOrderSystem.to_pymor>` an
``LTIModel`` :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du` (docs/reductions.md §8). Inputs are
:data:`flexmodal.INPUTS` in order, outputs the model's measurements in its ``output_names``
order; :func:`flexmodal.from_pymor` restores the names. The pyMOR model bears the flexmodal
model's name, which pyMOR keeps through ``to_lti()`` and its reductors (appending
``_first_order``, ``_reduced``), and :func:`flexmodal.from_pymor` checks it against ``like``.
"""

from __future__ import annotations

__all__ = ["lti_model", "pymor_iosys", "pymor_reductors", "second_order_model"]


def pymor_iosys():
    """The module ``pymor.models.iosys``, or ImportError saying how to install pyMOR."""
    try:
        import pymor.models.iosys as iosys
    except ImportError:
        raise ImportError("pyMOR is optional: pip install flexmodal[pymor]") from None
    return iosys


def second_order_model(M, E, K, B, Cp, Cv, D, name: str):
    """``SecondOrderModel.from_matrices(M, E, K, B, Cp, Cv, D)`` named ``name``."""
    return pymor_iosys().SecondOrderModel.from_matrices(M, E, K, B, Cp, Cv, D, name=name)


def lti_model(A, B, C, D, name: str):
    """``LTIModel.from_matrices(A, B, C, D)`` named ``name``."""
    return pymor_iosys().LTIModel.from_matrices(A, B, C, D, name=name)


def pymor_reductors():
    """(BTReductor, LQGBTReductor, IRKAReductor, SOBTReductor) from pyMOR."""
    pymor_iosys()
    from pymor.reductors.bt import BTReductor, LQGBTReductor
    from pymor.reductors.h2 import IRKAReductor
    from pymor.reductors.sobt import SOBTReductor

    return BTReductor, LQGBTReductor, IRKAReductor, SOBTReductor
