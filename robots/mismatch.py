"""The dynamics perturbations of the model-mismatch robots ``"planar3r-mismatch"`` and
``"puma560-mismatch"`` (:func:`~.registry.make_robot`): the true plant of the held-out
benchmark's mismatch condition, whose kinematics are the nominal robot's, bit for bit, and whose
inertia and gravity are not. No perturbation here is a uniform scale of M (which would leave the
dynamically consistent inverse unchanged): the links are scaled by different factors and a
point mass is added at the task point.

The planar 3R's is exact in its model (uniform rods, a point mass at the hand). The PUMA's model
is the printed table of coefficients (:class:`~.puma560.Puma560`), not a link table, so its
perturbation is the change that scaling the bodies of the Armstrong-Khatib-Burdick link table
(:mod:`~.akb`) and adding the payload makes, in the printed model's terms:
``printed + sum_b (s_b - 1) c_b + payload c_point`` (:func:`~.akb.perturbed_coefficients`).
That is exact for links 1-3 and the payload; of the wrist body's change it leaves out what the
printed model leaves out of the wrist altogether: its coupling to joint 4 (M14 up to 3.3e-4
kg m^2) and a q4-dependent 1e-5 kg m^2. tests/test_mismatch.py re-derives the coefficients.
"""

from __future__ import annotations

#: planar 3R: factors on the nominal link masses (1 kg each), links 1, 2, 3; the uniform rods'
#: moments of inertia m_i l_i^2 / 12 follow the masses
PLANAR3R_MASS_SCALE = (1.3, 0.8, 1.2)
#: planar 3R: a point mass at the hand, the end of link 3 (the task point) [kg]
PLANAR3R_PAYLOAD = 0.5

#: PUMA 560: factors on the mass and every inertia of the moving bodies, link 1, link 2, link 3
#: and the wrist (AKB links 4-6, one body with joints 5 and 6 locked); motor inertias unchanged
PUMA_LINK_SCALE = (1.3, 0.8, 1.2, 1.2)
#: PUMA 560: a point mass at the wrist centre, the task point (x, y) [kg]
PUMA_PAYLOAD = 1.0
#: PUMA 560: the perturbed inertia coefficients, in the order of
#: :data:`~.puma560.INERTIA_TERMS` [kg m^2], from PUMA_LINK_SCALE and PUMA_PAYLOAD by
#: :func:`~.akb.perturbed_coefficients`, rounded to 1e-6 (printed: 2.57, 1.38, 0.3, 0.744, 0, 0,
#: 0, 0.69, -0.134, 0.0238, 0, -0.134, -0.00397, 6.79, 0.744, 0, 0.333, 0.372, -0.011, 1.16, 0.2)
PUMA_MISMATCH_INERTIA = (
    2.52612, 1.697291, 0.547368, 1.267372, 0.00284, -0.021877, -0.021914,  # M11
    0.785205, -0.225907, 0.01905, -0.003809,  # M12
    -0.225907, -0.007779,  # M13
    7.329267, 1.267372, -0.021914,  # M22
    0.584226, 0.633686, -0.021957,  # M23
    1.411226,  # M33
    0.200328,  # M44
)
#: PUMA 560: the perturbed gravity constants (g1, g2, g3, g4) [N m], derived and rounded as the
#: inertia (printed: -37.2, -8.44, 1.02, 0.249)
PUMA_MISMATCH_GRAVITY = (-44.240029, -14.385203, 0.815167, 0.497929)
