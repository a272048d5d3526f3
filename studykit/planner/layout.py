"""The optimal control problem's variables per stage: the model state plus progress and time.

::

    X_k = [s_k (24, studykit.model.STATE), θ_k, θ̇_k, T_k]      T is a state with T_{k+1} = T_k
    U_k = [u_k (6, studykit.model.INPUT), v_k]                  v = progress acceleration θ̈

:data:`X` and :data:`U` extend the model's layouts with the progress parts, so every index in
the planner is a name (``x[X.theta]``, ``u[U.progress_acceleration]``).
"""

from __future__ import annotations

from .. import model

__all__ = ["X", "U", "NX", "NU"]

NX = model.N_STATE + 3
NU = model.N_INPUT + 1

#: Stage state: the model's 24 states, then progress θ (m), its rate θ̇ (m/s), end time T (s).
X = model.STATE.extend(NX, state=slice(0, model.N_STATE), theta=model.N_STATE, theta_rate=model.N_STATE + 1, end_time=model.N_STATE + 2)

#: Stage input: the model's 6 snaps, then the progress acceleration v (m/s²).
U = model.INPUT.extend(NU, snap=slice(0, model.N_INPUT), progress_acceleration=model.N_INPUT)
