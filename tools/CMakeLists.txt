# Command-line tools: cablecue-replay, cablecue-sim, cablecue-qpbench, cablecue-maneuver, ...
# (qp tools block)
# (maneuver tools block)
# (can tools block)
# (replay tools block)
