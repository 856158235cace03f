# Analytic reference problem for `kiteguard ss`: the outside of a sphere in
# d = 200 standard-normal inputs, failure when |u|^2 reaches the chi-square(200)
# quantile of Phi(-4.7534), so p_f = 1.0e-6 exactly (about 6 levels of 1000).
# Every direction fails once the radius is large enough: a chain must move the
# radius, a sum over all 200 inputs, which is where a proposal spread tied to
# the seeds' components went wrong (README, subset simulation).
problem: sphere
dimension: 200
beta: 4.7534
n_per_level: 1000
p_s: 0.1
seed: 0
