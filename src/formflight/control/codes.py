"""The integer codes the compiled kernel knows the laws by, and the room it keeps for a registered law.

Apart from the laws and their gains (:mod:`formflight.control.gains`,
:mod:`formflight.control.registry`), so that the kernel's sources hold only what it compiles.
"""

#: The built-in laws (:attr:`formflight.control.gains.ControllerKind.code`).
K_NSTSTSM, K_STSM, K_FNTSM, K_TSM = range(4)
#: A registered law (:mod:`formflight.control.registry`).
K_REGISTERED = 4
#: The geometric controller on SE(3) (:mod:`formflight.control.geometric`; the rigid-body plant only).
K_GEOMETRIC = 5
#: States a registered law may keep per channel (the kernel's z and z2 of each channel).
MAX_STATES = 2
#: Gains a registered law may take per channel.
MAX_GAINS = 8
