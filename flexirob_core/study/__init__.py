"""The iCub study (Droniou et al.) reproduced on the simulated LWR (SPEC §11).

A stick with a ball tip of unknown geometry is on the flange; a fixed camera sees the tip with
noise. Learners learn tip = f(q) online while a closed-loop controller reaches targets of the
asterisk task. Modules, one concept each:

- :mod:`.tool` — the unknown tool and the noisy, optionally delayed camera;
- :mod:`.models` — what the controller believes about tip = f(q): CAD, tool-aware, learned;
- :mod:`.joint_impedance` — the compliant joint-impedance velocity controller (torque level);
- :mod:`.arm` — the arm driven by joint-velocity commands: physics (pybullet, 1 kHz) or kinematic;
- :mod:`.reaching` — ξ̇* = λ(ξ* − ξ), q̇ = J#ξ̇* + P q̇₀, safe exploration, reflex, ball contact;
- :mod:`.tasks` — the asterisk in contexts A and B, the moving target of context C;
- :mod:`.episode` — one closed-loop run of a model on a task for a simulated duration;
- :mod:`.experiments` — the paper's protocol (Figs. 4–8) and its summary;
- :mod:`.figures` — the figures.
"""
