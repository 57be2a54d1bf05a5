// The batch evaluator in one include: compile clips once (compiled_clip.h), keep a context per
// playing instance (sampling_context.h), sample many instances per job (sample_job.h), convert to
// model space (local_to_model_job.h), spread big jobs over a fixed pool (worker_pool.h), and pick
// or force the SIMD target (simd_target.h).
#pragma once

#include "inbetween/batch/compiled_clip.h"
#include "inbetween/batch/local_to_model_job.h"
#include "inbetween/batch/sample_job.h"
#include "inbetween/batch/sampling_context.h"
#include "inbetween/batch/simd_target.h"
#include "inbetween/batch/worker_pool.h"
