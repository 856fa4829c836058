"""Hindsight relabelling as a library below the stages: which steps of an episode get a hindsight
instruction and with what reward (:mod:`lanro.hindsight.relabelling`), and the relabelled copy of a
recorded episode (:mod:`lanro.hindsight.records`). ``lanro-relabel`` writes datasets with it and the
online trainer relabels replayed transitions with it, so neither stage imports the other."""
