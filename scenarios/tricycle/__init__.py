"""The split-crank FES tricycle of paper 003: cadence control with the adaptive admittance motor
controller, the rider model, volitional effort and the crank-angle stimulation windows."""
