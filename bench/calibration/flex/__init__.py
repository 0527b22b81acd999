"""The simulator against ACRONYM's FleX labels: the tools that read labelled ACRONYM folders.

They sit next to the dataset readers (`bench.data.acronym`) so that `sim/` itself reads no
dataset. `acronym_h5` turns an ACRONYM grasp file into a `SimObject` with its grasps and FleX
labels; `agreement` samples grasp pools and tabulates agreement (`grasp-bench evaluate
--acronym`); `motion` compares the object's motion with FleX's; `calibrate` searches
`SimConfig` jointly over such folders (docs/simulator.md).
"""
