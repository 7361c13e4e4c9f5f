name: ladrc-robustness
kind: ladrc
description: Fixed nominal LADRC on processes with varied time constant T (robustness family, Herbst 2013)
experiment: robustness
params: {parameter: T, discrete: false}
