"""The law (16), u_i, and the digital integral's update, w_i, printed from the derivation by
``python -m lyapforce.export.lawgen``: do not edit."""

C_LAW = 'p->f_d[i] + g[i] - p->kd*xdot[i] + p->kf*(-fm[i] + p->f_d[i]) + p->ki*s->w[i] + p->kp*(-x[i] + xd[i])'
PYTHON_LAW = 'p.f_d[i] + g[i] - p.kd*xdot[i] + p.kf*(-fm[i] + p.f_d[i]) + p.ki*s.w[i] + p.kp*(-x[i] + xd[i])'
C_INTEGRAL = 'p->T*(-fm[i] + p->f_d[i]) + s->w[i]'
PYTHON_INTEGRAL = 'p.T*(-fm[i] + p.f_d[i]) + s.w[i]'
LAW_HASH = '3f20957de47c2265e8b06995e2223c34a36e4f877b5576df4c6df6f9f953c68a'
