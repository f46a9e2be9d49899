# The paper's reduced model (Eq. 9): manufacturer's platform filter at 1 Hz and the MPI
# platform's 35 ms delay, in every degree of freedom.
name: mpi-reduced-fb1
blocks:
  - effect: platform_filter
    fb_hz: 1.0
  - effect: delay
    tau_s: 0.035
