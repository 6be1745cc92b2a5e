# The paper's 2.5 km route over 10 seeds, every method and every ablation (ten methods a
# run): the distribution behind docs/sweeps.md's table. About 7 CPU-minutes a run
# (426 s measured, peak RSS 672 MB; docs/sweeps.md): ~71 CPU-minutes in all:
#   minesim sweep sweeps/paper_route_seeds.yaml -o out/paper_seeds --workers 2
#   minesim sweep sweeps/paper_route_seeds.yaml -o out/paper_seeds --ray auto
name: paper_route_seeds
scenarios: [paper_route]
seeds: {start: 0, stop: 10}
ablations: true
resources: {cpus: 1, memory_mb: 1000}   # 672 MB measured, with headroom
