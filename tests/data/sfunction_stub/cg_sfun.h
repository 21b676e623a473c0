/* stand-in for Simulink's cg_sfun.h (code-generation epilogue): nothing to do here */
