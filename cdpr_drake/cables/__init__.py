"""The cables and winches: the winch and cable law, the elastic catenary, sagging cables.

* :mod:`~cdpr_drake.cables.winch_law`: cable tension from stretch, the spool's step, the motor
  driver's latch and the encoder (compiled; the systems call them every step);
* :mod:`~cdpr_drake.cables.catenary`: the elastic catenary of one cable (Irvine);
* :mod:`~cdpr_drake.cables.sag`: the platform's statics and kinematics with sagging cables.
"""
