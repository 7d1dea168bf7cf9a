"""The law (16), u_i, printed from the derivation by ``python -m lyapforce.export.lawgen``: do not edit."""

C_LAW = 'p->f_d[i] + g[i] - p->kd*xdot[i] + p->kf*(-fm[i] + p->f_d[i]) + p->ki*s->w[i] + p->kp*(-x[i] + xd[i])'
PYTHON_LAW = 'p.f_d[i] + g[i] - p.kd*xdot[i] + p.kf*(-fm[i] + p.f_d[i]) + p.ki*s.w[i] + p.kp*(-x[i] + xd[i])'
LAW_HASH = '75df5e039a6d916fcc2a644d6385996b3b5058cdfea79fc11d1fd3ddceed2182'
