"""Closed-loop position control of a DEA: the loop, its recording, analysis and experiments.

- :mod:`~dea_controller.laws`: the control laws (PBSMC, PID, open loop); ROS-free.
- :mod:`~dea_controller.loop`: references, the voltage map, the per-sample decision of a
  controller and the ROS-free closed loop; ROS-free.
- :mod:`~dea_controller.nodes`: the loop's nodes (reference generator, the three controllers).
- :mod:`~dea_controller.recording`: the recorder node, the bag writer and reader, recovery.
- :mod:`~dea_controller.analysis`: eq. (17) from bags, the paper's figures, the report,
  model identification; ROS-free.
- :mod:`~dea_controller.experiments`: the Table 3 sweep, its processes, gain tuning.

Dependencies point down that list's reverse: experiments on analysis, recording and the loop;
analysis on recording; the nodes on the loop and the laws; everything on ``dea_interfaces``. The
loop and its nodes import neither rosbags, matplotlib nor ``dea_hardware``.
"""
