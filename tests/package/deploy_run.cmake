# package.deploy's test command: a drawer-open checkpoint from the plare program (tiny data, a
# few BC updates), then examples/deploy acting on it for 5 ticks at 10 Hz.
# cmake -DPLARE=... -DDEPLOY=... -DWORK=... -P deploy_run.cmake
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(step_output "${out}" PARENT_SCOPE)
endfunction()
step(${PLARE} generate --task drawer-open --episodes 2 --seed 3 --out ${WORK}/ds --quiet)
step(${PLARE} label --dataset ${WORK}/ds --pairs 20 --segment-length 10 --seed 1 --out ${WORK}/labels --quiet)
step(${PLARE} train --dataset ${WORK}/ds --labels ${WORK}/labels --algo bc --hidden 8,8 --steps 4
     --batch 4 --eval-episodes 0 --seed 1 --out ${WORK}/run --quiet)
step(${DEPLOY} ${WORK}/run --task drawer-open --hz 10 --steps 5)
message("${step_output}")
if(NOT step_output MATCHES "5 actions at 10.0 Hz")
  message(FATAL_ERROR "deploy did not run 5 actions at 10 Hz")
endif()
file(REMOVE_RECURSE ${WORK})
