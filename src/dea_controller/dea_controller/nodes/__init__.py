"""The loop's nodes: the reference generator and the PBSMC, PID and open-loop controllers."""
