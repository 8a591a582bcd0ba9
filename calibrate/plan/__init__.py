"""Planning a calibration before measuring it: the cell's declaration, the predicted accuracy of a plan
from the Cramér-Rao bound, and the plan that minimises the predicted TCP error at the working poses (issue 25)."""
