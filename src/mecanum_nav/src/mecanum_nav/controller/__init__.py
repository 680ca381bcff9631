"""The MPC-DCBF controller: settings, the MPC, the problem layouts, the QP (SCP) and NLP back-ends.
The only layer that imports CasADi; settings.py does not, so it can be read without loading solvers."""
