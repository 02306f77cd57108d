"""Formulas as the paper prints them, for tests that show where the print is wrong."""

import numpy as np


def printed_torque(q1, dq1, q2, dq2, u, p):
    """Eq. robotcontrol exactly as printed (last term with a + sign)."""
    I, J, k, mgl = p.link_inertia, p.rotor_inertia, p.stiffness, p.mgl
    g = mgl / I
    c = np.cos(q1)
    return (I * J / k) * (u - g * np.sin(q1) * (dq1**2 + g * c + k / I) + (k / I) * (q1 - q2) * (k / I + k / J + g * c))
