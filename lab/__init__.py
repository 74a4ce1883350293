"""Experiments that need both programs' halves in one process: the controller core and the
plant's simulator in lockstep, with what real time does to them (stalls, lost states) made
explicit and reproducible. Benchmarks, studies and tests build on it; neither `controller` nor
`plant` may import it.
"""
