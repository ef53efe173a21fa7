"""The float design: MPC gains, observer, the controller, its closed loop and analysis.

:mod:`.gains` (batch, Riccati, DARE), :mod:`.observer` (Kalman, poles),
:mod:`.controller` (the controller over the delay-augmented state),
:mod:`.stimuli` (the scenarios' inputs), :mod:`.closed_loop` (one loop step,
event and LTI engines, with the truth plant), :mod:`.synthesis` (design file
to :class:`~fbagen.design.controller.ControllerDesign`), :mod:`.analysis`,
:mod:`.noise`, :mod:`.summary` and :mod:`.run`.
"""
