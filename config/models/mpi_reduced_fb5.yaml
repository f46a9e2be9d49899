# The paper's reduced model (Eq. 9): manufacturer's platform filter at 5 Hz and the MPI
# platform's 35 ms delay, in every degree of freedom.
name: mpi-reduced-fb5
blocks:
  - effect: platform_filter
    fb_hz: 5.0
  - effect: delay
    tau_s: 0.035
