//! FMI 3.0 Co-Simulation: the same models as FMI 3.0 FMUs, and the model description of the
//! standard (written for this project's FMUs, read for any FMU by the importer).
//!
//! - [`ffi`]: the C types of `fmi3PlatformTypes.h` / `fmi3FunctionTypes.h`, by hand.
//! - [`export`] and [`crate::export_fmu3!`]: the glue that serves a [`crate::Model`] as the
//!   `fmi3*` functions, on top of the FMI 2.0 glue's instance, checks and state machine.
//! - [`description`]: FMI 3.0's `modelDescription.xml` as serde types, and how a model's
//!   variable table becomes one (arrays with dimensions, Float64/Int32/Enumeration/Boolean/
//!   String, the same units and dependencies).
//!
//! It lives in this crate, beside FMI 2.0, because this crate is the project's C boundary:
//! all `unsafe` and all C types, with the same rules (every block's SAFETY comment).

pub mod description;
pub mod export;
pub mod ffi;

/// Exports the FMI 3.0 functions for a [`crate::Model`] type, plus
/// `skipsim_fmi3_model_description` for the packager, beside [`crate::export_fmu!`]'s FMI 2.0
/// ones (the symbol names differ, so one library serves both standards):
///
/// ```ignore
/// fmi2::export_fmu!(crate::fmu::WaterFmu);
/// fmi2::export_fmu3!(crate::fmu::WaterFmu);
/// ```
#[macro_export]
macro_rules! export_fmu3 {
    ($model:ty) => {
        #[allow(
            unsafe_code,
            non_snake_case,
            unused_imports,
            clippy::missing_safety_doc,
            clippy::too_many_arguments
        )]
        mod __fmi3_exports {
            use super::*;
            use std::ffi::c_char;
            use $crate::export as e2;
            use $crate::fmi3::export as e;
            use $crate::fmi3::ffi::*;
            type M = $model;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                e::version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                unsafe { e::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                name: fmi3String,
                _token: fmi3String,
                _res: fmi3String,
                _visible: fmi3Boolean,
                _logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                unsafe { e::instantiate_other::<M>("fmi3InstantiateModelExchange", name, env, log) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                logging: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required: *const fmi3ValueReference,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                intermediate: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                unsafe {
                    e::instantiate_co_simulation::<M>(
                        name,
                        token,
                        res,
                        visible,
                        logging,
                        event_mode_used,
                        early_return_allowed,
                        required,
                        n_required,
                        env,
                        log,
                        intermediate,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                name: fmi3String,
                _token: fmi3String,
                _res: fmi3String,
                _visible: fmi3Boolean,
                _logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: fmi3ClockUpdateCallback,
                _lock: fmi3LockPreemptionCallback,
                _unlock: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                unsafe {
                    e::instantiate_other::<M>("fmi3InstantiateScheduledExecution", name, env, log)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                unsafe { e2::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tol_defined: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                stop_defined: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                unsafe {
                    e::enter_initialization_mode::<M>(c, tol_defined, tol, start, stop_defined, stop)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                unsafe { e::exit_initialization_mode::<M>(c) }
            }
            $crate::__fmi3_refused!(M; fmi3EnterEventMode() "this FMU has no event mode (hasEventMode=\"false\")");
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                unsafe { e2::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                unsafe { e2::reset::<M>(c) }
            }

            $crate::__fmi3_no_type!(M; fmi3GetFloat32, "Float32", f32, v: *mut fmi3Float32, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::get_float64::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3GetInt8, "Int8", i8, v: *mut fmi3Int8, n: usize);
            $crate::__fmi3_no_type!(M; fmi3GetUInt8, "UInt8", u8, v: *mut fmi3UInt8, n: usize);
            $crate::__fmi3_no_type!(M; fmi3GetInt16, "Int16", i16, v: *mut fmi3Int16, n: usize);
            $crate::__fmi3_no_type!(M; fmi3GetUInt16, "UInt16", u16, v: *mut fmi3UInt16, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Int32,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::get_int32::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3GetUInt32, "UInt32", u32, v: *mut fmi3UInt32, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Int64,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::get_int64::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3GetUInt64, "UInt64", u64, v: *mut fmi3UInt64, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Boolean,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::get_boolean::<M>(c, vr, nvr, v, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3String,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::get_string::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3GetBinary, "Binary", u8, sizes: *mut usize, v: *mut fmi3Binary, n: usize);
            $crate::__fmi3_no_type!(M; fmi3GetClock, "Clock", u8, v: *mut fmi3Clock);

            $crate::__fmi3_no_type!(M; fmi3SetFloat32, "Float32", f32, v: *const fmi3Float32, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Float64,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::set_float64::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3SetInt8, "Int8", i8, v: *const fmi3Int8, n: usize);
            $crate::__fmi3_no_type!(M; fmi3SetUInt8, "UInt8", u8, v: *const fmi3UInt8, n: usize);
            $crate::__fmi3_no_type!(M; fmi3SetInt16, "Int16", i16, v: *const fmi3Int16, n: usize);
            $crate::__fmi3_no_type!(M; fmi3SetUInt16, "UInt16", u16, v: *const fmi3UInt16, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Int32,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::set_int32::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3SetUInt32, "UInt32", u32, v: *const fmi3UInt32, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Int64,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::set_int64::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3SetUInt64, "UInt64", u64, v: *const fmi3UInt64, n: usize);
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Boolean,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::set_boolean::<M>(c, vr, nvr, v, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3String,
                n: usize,
            ) -> fmi3Status {
                unsafe { e::set_string::<M>(c, vr, nvr, v, n) }
            }
            $crate::__fmi3_no_type!(M; fmi3SetBinary, "Binary", u8, sizes: *const usize, v: *const fmi3Binary, n: usize);
            $crate::__fmi3_no_type!(M; fmi3SetClock, "Clock", u8, v: *const fmi3Clock);

            $crate::__fmi3_refused!(M; fmi3GetNumberOfVariableDependencies(vr: fmi3ValueReference, n: *mut usize)
                "the dependencies are declared in the model description only \
                 (providesPerElementDependencies=\"false\")");
            $crate::__fmi3_refused!(M; fmi3GetVariableDependencies(
                dependent: fmi3ValueReference,
                element_dependent: *mut usize,
                independents: *mut fmi3ValueReference,
                element_independents: *mut usize,
                kinds: *mut fmi3DependencyKind,
                n: usize
            ) "the dependencies are declared in the model description only \
               (providesPerElementDependencies=\"false\")");

            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { e2::get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
                unsafe { e2::set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { e2::free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                unsafe { e2::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                buf: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                unsafe { e2::serialize_fmu_state::<M>(c, s, buf as *mut c_char, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                buf: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                unsafe { e2::deserialize_fmu_state::<M>(c, buf as *const c_char, size, s) }
            }

            $crate::__fmi3_refused!(M; fmi3GetDirectionalDerivative(
                unknowns: *const fmi3ValueReference,
                n_unknowns: usize,
                knowns: *const fmi3ValueReference,
                n_knowns: usize,
                seed: *const fmi3Float64,
                n_seed: usize,
                sensitivity: *mut fmi3Float64,
                n_sensitivity: usize
            ) "no directional derivatives (providesDirectionalDerivatives=\"false\")");
            $crate::__fmi3_refused!(M; fmi3GetAdjointDerivative(
                unknowns: *const fmi3ValueReference,
                n_unknowns: usize,
                knowns: *const fmi3ValueReference,
                n_knowns: usize,
                seed: *const fmi3Float64,
                n_seed: usize,
                sensitivity: *mut fmi3Float64,
                n_sensitivity: usize
            ) "no adjoint derivatives (providesAdjointDerivatives=\"false\")");
            $crate::__fmi3_refused!(M; fmi3EnterConfigurationMode() "this FMU has no structural parameters");
            $crate::__fmi3_refused!(M; fmi3ExitConfigurationMode() "this FMU has no structural parameters");
            $crate::__fmi3_refused!(M; fmi3GetIntervalDecimal(
                vr: *const fmi3ValueReference,
                nvr: usize,
                intervals: *mut fmi3Float64,
                qualifiers: *mut fmi3IntervalQualifier
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3GetIntervalFraction(
                vr: *const fmi3ValueReference,
                nvr: usize,
                counters: *mut fmi3UInt64,
                resolutions: *mut fmi3UInt64,
                qualifiers: *mut fmi3IntervalQualifier
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3GetShiftDecimal(
                vr: *const fmi3ValueReference,
                nvr: usize,
                shifts: *mut fmi3Float64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3GetShiftFraction(
                vr: *const fmi3ValueReference,
                nvr: usize,
                counters: *mut fmi3UInt64,
                resolutions: *mut fmi3UInt64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3SetIntervalDecimal(
                vr: *const fmi3ValueReference,
                nvr: usize,
                intervals: *const fmi3Float64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3SetIntervalFraction(
                vr: *const fmi3ValueReference,
                nvr: usize,
                counters: *const fmi3UInt64,
                resolutions: *const fmi3UInt64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3SetShiftDecimal(
                vr: *const fmi3ValueReference,
                nvr: usize,
                shifts: *const fmi3Float64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3SetShiftFraction(
                vr: *const fmi3ValueReference,
                nvr: usize,
                counters: *const fmi3UInt64,
                resolutions: *const fmi3UInt64
            ) "this FMU has no clocks");
            $crate::__fmi3_refused!(M; fmi3EvaluateDiscreteStates() "this FMU has no event mode");
            $crate::__fmi3_refused!(M; fmi3UpdateDiscreteStates(
                discrete_states_need_update: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                nominals_changed: *mut fmi3Boolean,
                values_changed: *mut fmi3Boolean,
                next_event_time_defined: *mut fmi3Boolean,
                next_event_time: *mut fmi3Float64
            ) "this FMU has no event mode");

            // Model Exchange (never instantiated: fmi3InstantiateModelExchange refuses)
            $crate::__fmi3_refused!(M; fmi3EnterContinuousTimeMode() "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3CompletedIntegratorStep(
                no_set_prior: fmi3Boolean,
                enter_event_mode: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean
            ) "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3SetTime(time: fmi3Float64) "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3SetContinuousStates(x: *const fmi3Float64, n: usize)
                "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetContinuousStateDerivatives(dx: *mut fmi3Float64, n: usize)
                "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetEventIndicators(z: *mut fmi3Float64, n: usize)
                "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetContinuousStates(x: *mut fmi3Float64, n: usize)
                "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetNominalsOfContinuousStates(x: *mut fmi3Float64, n: usize)
                "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetNumberOfEventIndicators(n: *mut usize) "a Co-Simulation FMU only");
            $crate::__fmi3_refused!(M; fmi3GetNumberOfContinuousStates(n: *mut usize) "a Co-Simulation FMU only");

            // Co-Simulation
            $crate::__fmi3_refused!(M; fmi3EnterStepMode() "this FMU has no event mode: it is in Step Mode \
                after fmi3ExitInitializationMode");
            $crate::__fmi3_refused!(M; fmi3GetOutputDerivatives(
                vr: *const fmi3ValueReference,
                nvr: usize,
                orders: *const fmi3Int32,
                values: *mut fmi3Float64,
                n: usize
            ) "no output derivatives (maxOutputDerivativeOrder=\"0\")");
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_set_prior: fmi3Boolean,
                event_handling_needed: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                early_return: *mut fmi3Boolean,
                last_successful_time: *mut fmi3Float64,
            ) -> fmi3Status {
                unsafe {
                    e::do_step::<M>(
                        c,
                        t,
                        h,
                        no_set_prior,
                        event_handling_needed,
                        terminate,
                        early_return,
                        last_successful_time,
                    )
                }
            }
            // Scheduled Execution
            $crate::__fmi3_refused!(M; fmi3ActivateModelPartition(clock: fmi3ValueReference, time: fmi3Float64)
                "a Co-Simulation FMU only");

            /// The FMI 3.0 model description of this binary, for the packager (not FMI).
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn skipsim_fmi3_model_description(
                buf: *mut c_char,
                size: usize,
            ) -> usize {
                unsafe { e::model_description_xml::<M>(buf, size) }
            }
        }
    };
}

/// [`export_fmu3!`]'s functions of capabilities the FMUs declare false or of interface
/// types they do not implement: refused, each with its reason. Not for other use.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_refused {
    ($model:ty; $name:ident ( $($arg:ident : $ty:ty),* ) $why:literal) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: $crate::fmi3::ffi::fmi3Instance,
            $($arg: $ty),*
        ) -> $crate::fmi3::ffi::fmi3Status {
            $(let _ = $arg;)*
            // the FMI 2.0 glue's refusal, logged under the FMI 3.0 name
            unsafe { $crate::export::unsupported::<$model>(c, stringify!($name), $why) }
        }
    };
}

/// [`export_fmu3!`]'s gets and sets of types the FMUs have no variables of. Not for other
/// use.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_type {
    ($model:ty; $name:ident, $tyname:literal, $vty:ty $(, $arg:ident : $ty:ty)*) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: $crate::fmi3::ffi::fmi3Instance,
            vr: *const $crate::fmi3::ffi::fmi3ValueReference,
            nvr: usize,
            $($arg: $ty),*
        ) -> $crate::fmi3::ffi::fmi3Status {
            $(let _ = $arg;)*
            unsafe {
                $crate::fmi3::export::no_such_type::<$model>(c, stringify!($name), $tyname, vr, nvr)
            }
        }
    };
}
