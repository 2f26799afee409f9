# Where prepared datasets, downloads and learned evaluators are cached.
# Override with STOCHMOTION_CACHE or `paths.cache_dir=...`.
cache_dir: ${stochmotion_cache_dir:}  # stochmotion.project.default_cache_dir
# Where the real releases are looked for when data.source is not given.
data_dir: ${oc.env:STOCHMOTION_DATA,../shared/data}
