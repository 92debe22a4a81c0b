# A damped Duffing oscillator (a hardening spring): x' = y, y' = -x - x^3 - y / 2. Its energy
# x^2/2 + x^4/4 + y^2/2 never grows (its rate is -y^2/2), so every trajectory from the initial
# disc (energy <= 1.39) stays below the energy of the unsafe set (>= 2): the system is safe.
# x^2 + y^2 grows somewhere on every circle around the origin (its rate is -2 x^3 y - y^2), so
# the barrier must follow the energy's shape (sum of squares needs degree 4).
name: damped_duffing
variables: [x, y]
field: ["y", "-x - x**3 - 0.5 * y"]   # x' = f(x); + - * / ** exp sin cos tanh only
domain: {low: [-2.5, -2.5], high: [2.5, 2.5]}
initial: {ball: {centre: [1, 0], radius: 0.25}}
unsafe: {union: [{ball: {centre: [0, 2.25], radius: 0.25}}, {polynomial: "x - 2"}]}   # x >= 2
