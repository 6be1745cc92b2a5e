# The paper's 2.5 km route over 10 seeds, every method and every ablation (12 estimates a
# run): the distribution behind docs/sweeps.md's table. About 10 CPU-minutes a run
# (docs/sweeps.md): ~1 h 40 min of CPU, so run it on the cores you have:
#   minesim sweep sweeps/paper_route_seeds.yaml -o out/paper_seeds --workers 2
#   minesim sweep sweeps/paper_route_seeds.yaml -o out/paper_seeds --ray auto
name: paper_route_seeds
scenarios: [paper_route]
seeds: {start: 0, stop: 10}
ablations: true
resources: {cpus: 1, memory_mb: 2500}
