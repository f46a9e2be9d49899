# The paper's reduced model (Eq. 9): manufacturer's platform filter at 10 Hz and the MPI
# platform's 35 ms delay, in every degree of freedom.
name: mpi-reduced-fb10
blocks:
  - effect: platform_filter
    fb_hz: 10.0
  - effect: delay
    tau_s: 0.035
