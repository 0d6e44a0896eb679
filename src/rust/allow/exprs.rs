//! Blocks, statements, patterns, macros and expressions of reached
//! functions against the allow-list.

use super::*;

impl Crate {
    pub(super) fn block(
        &mut self,
        ctx: &Ctx,
        b: &syn::Block,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        scope.locals.push(Vec::new());
        let r = (|| {
            for s in &b.stmts {
                self.stmt(ctx, s, scope, found)?;
            }
            Ok(())
        })();
        scope.locals.pop();
        r
    }

    pub(super) fn stmt(
        &mut self,
        ctx: &Ctx,
        s: &Stmt,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match s {
            Stmt::Local(l) => {
                self.attrs(ctx, &l.attrs)?;
                if let Pat::Type(pt) = &l.pat {
                    self.ty(ctx, &pt.ty, scope, found)?;
                }
                if let Some(init) = &l.init {
                    self.expr(ctx, &init.expr, scope, found)?;
                    if let Some((_, d)) = &init.diverge {
                        self.expr(ctx, d, scope, found)?;
                    }
                }
                self.pat(ctx, &l.pat, scope, found)
            }
            Stmt::Expr(e, _) => self.expr(ctx, e, scope, found),
            Stmt::Macro(m) => {
                self.attrs(ctx, &m.attrs)?;
                self.mac(ctx, &m.mac, scope, found)
            }
            Stmt::Item(i) => Err(self.refuse(
                ctx,
                "an item inside a function body".into(),
                i.span(),
                "define functions, constants and imports at module level",
            )),
        }
    }

    pub(super) fn mac(
        &mut self,
        ctx: &Ctx,
        m: &syn::Macro,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        let name = path_string(&m.path);
        let bare = name
            .strip_prefix("std::")
            .or_else(|| name.strip_prefix("core::"))
            .unwrap_or(&name);
        if !MACROS.contains(&bare) || self.macro_rules.contains(bare) {
            return Err(self.refuse(
                ctx,
                format!("the macro `{name}!`"),
                m.span(),
                "reached code may use only `assert!`, `assert_eq!`, `assert_ne!`, their `debug_` forms, `panic!` and \
                 `unreachable!` (other macros expand to code the checker does not see: `println!` is I/O, `cfg!` \
                 differs between builds, ...)",
            ));
        }
        let args = m
            .parse_body_with(Punctuated::<Expr, syn::Token![,]>::parse_terminated)
            .map_err(|e| {
                self.refuse(
                    ctx,
                    format!("the arguments of `{name}!` ({e})"),
                    m.span(),
                    "write the macro's arguments as expressions",
                )
            })?;
        for a in &args {
            self.expr(ctx, a, scope, found)?;
        }
        Ok(())
    }

    pub(super) fn pat(
        &mut self,
        ctx: &Ctx,
        p: &Pat,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match p {
            Pat::Ident(i) => {
                self.attrs(ctx, &i.attrs)?;
                if let Some((_, sub)) = &i.subpat {
                    self.pat(ctx, sub, scope, found)?;
                }
                scope.bind(i.ident.to_string());
                Ok(())
            }
            Pat::Lit(_) | Pat::Rest(_) | Pat::Wild(_) => Ok(()),
            Pat::Range(r) => {
                for e in r.start.iter().chain(r.end.iter()) {
                    self.expr(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Or(o) => {
                for c in &o.cases {
                    self.pat(ctx, c, scope, found)?;
                }
                Ok(())
            }
            Pat::Paren(pp) => self.pat(ctx, &pp.pat, scope, found),
            Pat::Reference(r) => self.pat(ctx, &r.pat, scope, found),
            Pat::Slice(s) => {
                for e in &s.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Tuple(t) => {
                for e in &t.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Type(t) => {
                self.ty(ctx, &t.ty, scope, found)?;
                self.pat(ctx, &t.pat, scope, found)
            }
            Pat::Path(pp) => self.path_value(
                ctx,
                pp.qself.as_ref(),
                &pp.path,
                pp.span(),
                scope,
                found,
                false,
            ),
            Pat::TupleStruct(ts) => {
                self.path_value(
                    ctx,
                    ts.qself.as_ref(),
                    &ts.path,
                    ts.span(),
                    scope,
                    found,
                    true,
                )?;
                for e in &ts.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Struct(ps) => {
                self.path_value(
                    ctx,
                    ps.qself.as_ref(),
                    &ps.path,
                    ps.span(),
                    scope,
                    found,
                    false,
                )?;
                for f in &ps.fields {
                    self.pat(ctx, &f.pat, scope, found)?;
                }
                Ok(())
            }
            other => Err(self.refuse(
                ctx,
                format!("the pattern `{}`", quote::ToTokens::to_token_stream(other)),
                other.span(),
                "use plain patterns (bindings, literals, tuples, enum variants)",
            )),
        }
    }

    /// A path in value position (`call`: it is called).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn path_value(
        &mut self,
        ctx: &Ctx,
        qself: Option<&syn::QSelf>,
        path: &syn::Path,
        span: Span,
        scope: &Scope,
        found: &mut Found,
        call: bool,
    ) -> Result<(), Refusal> {
        for s in &path.segments {
            self.generic_args(ctx, &s.arguments, scope, found)?;
        }
        let segs = segments(path);
        let shown = path_string(path);
        let last = segs.last().cloned().unwrap_or_default();
        let assoc_ok = |n: &str| {
            METHODS.contains(&n)
                || ASSOC.contains(&n)
                || n.chars()
                    .all(|c| c.is_ascii_uppercase() || c == '_' || c.is_ascii_digit())
        };
        if let Some(q) = qself {
            // `<T as Float>::name`
            self.ty(ctx, &q.ty, scope, found)?;
            let tr: Vec<String> = segs[..q.position].to_vec();
            let tr_ok = match self.resolve_relative(ctx.module, &tr, 0) {
                Res::External(e) => external_allowed(&e),
                _ => false,
            };
            if tr_ok
                && segs.len() == q.position + 1
                && assoc_ok(&last)
                && !self.crate_methods.contains_key(&last)
            {
                return Ok(());
            }
            return Err(self.refuse(
                ctx,
                format!(
                    "`<{} as {}>::{last}`",
                    quote::ToTokens::to_token_stream(&*q.ty),
                    tr.join("::")
                ),
                span,
                "call only the `Float` trait's functions on `T`",
            ));
        }
        let res = if segs.len() == 1 && PRIMITIVES.contains(&segs[0].as_str()) {
            Res::Primitive
        } else if segs.len() == 2
            && PRIMITIVES.contains(&segs[0].as_str())
            && !scope.generics.contains(&segs[0])
        {
            // `f64::max`, `f64::EPSILON`
            if assoc_ok(&segs[1]) && !self.crate_methods.contains_key(&segs[1]) {
                return Ok(());
            }
            Res::External(shown.clone())
        } else {
            self.resolve(ctx.module, &segs, scope)
        };
        let bad = |this: &Self, what: String, fix: &str| Err(this.refuse(ctx, what, span, fix));
        match res {
            Res::Local => Ok(()),
            Res::Generic => {
                if segs.len() == 1 {
                    // A const generic used as a value.
                    return Ok(());
                }
                if segs.len() == 2 && assoc_ok(&segs[1]) && !self.crate_methods.contains_key(&segs[1]) {
                    Ok(())
                } else {
                    bad(
                        self,
                        format!("`{shown}`"),
                        "call only the `Float` trait's functions on `T` (`T::from`, `T::zero`, `T::one`, ...)",
                    )
                }
            }
            Res::Primitive => Ok(()),
            Res::Crate(m, n, d) => match d {
                Def::Fn => {
                    found.fns.push((m, n));
                    Ok(())
                }
                Def::Const => {
                    found.consts.push((m, n));
                    Ok(())
                }
                Def::Struct => self.use_type(ctx, &m, &n, scope, found),
                Def::Static => bad(
                    self,
                    format!("static `{n}`"),
                    "a static keeps state between calls (or is shared): the shipped controller's n-th call may \
                     differ from every call the proof makes; use a `const`, or pass the state in as an input",
                ),
                Def::Enum | Def::Mod => bad(self, format!("`{shown}`"), "name a value"),
                Def::Other(kind) => bad(
                    self,
                    format!("`{shown}` (a {kind})"),
                    "reached code may call the crate's free functions and read its constants",
                ),
            },
            Res::Variant(m, e) => self.use_type(ctx, &m, &e, scope, found),
            Res::External(e) => {
                let is_value = external_allowed(&e)
                    && (call && matches!(e.as_str(), "Some")
                        || !call && (e.contains("consts::") || e.contains("Ordering::") || e.contains("Class::") || e == "None" || e.starts_with("std::f64::") || e.starts_with("core::f64::")));
                // `Float::max(a, b)`, `portcheck_float::Float::sqrt(x)`.
                let trait_fn = segs.len() >= 2 && {
                    let tr = &segs[..segs.len() - 1];
                    matches!(self.resolve(ctx.module, tr, scope), Res::External(t) if external_allowed(&t) && !t.contains("::Class") && !t.contains("Ordering"))
                        && assoc_ok(&last)
                        && !self.crate_methods.contains_key(&last)
                };
                if is_value || trait_fn {
                    Ok(())
                } else {
                    bad(self, format!("`{e}`"), external_fix(&e))
                }
            }
        }
    }

    pub(super) fn expr(
        &mut self,
        ctx: &Ctx,
        e: &Expr,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        macro_rules! each {
            ($it:expr) => {{
                for x in $it {
                    self.expr(ctx, x, scope, found)?;
                }
                Ok(())
            }};
        }
        let attrs = expr_attrs(e);
        self.attrs(ctx, attrs)?;
        match e {
            Expr::Array(a) => each!(&a.elems),
            Expr::Assign(a) => each!([&*a.left, &*a.right]),
            Expr::Binary(b) => each!([&*b.left, &*b.right]),
            Expr::Unary(u) => self.expr(ctx, &u.expr, scope, found),
            Expr::Paren(p) => self.expr(ctx, &p.expr, scope, found),
            Expr::Group(g) => self.expr(ctx, &g.expr, scope, found),
            Expr::Lit(_) => Ok(()),
            Expr::Tuple(t) => each!(&t.elems),
            Expr::Index(i) => each!([&*i.expr, &*i.index]),
            Expr::Field(f) => self.expr(ctx, &f.base, scope, found),
            Expr::Reference(r) => self.expr(ctx, &r.expr, scope, found),
            Expr::Repeat(r) => each!([&*r.expr, &*r.len]),
            Expr::Range(r) => each!(r.start.iter().chain(r.end.iter()).map(|b| &**b)),
            Expr::Try(t) => self.expr(ctx, &t.expr, scope, found),
            Expr::Return(r) => each!(r.expr.iter().map(|b| &**b)),
            Expr::Break(b) => each!(b.expr.iter().map(|b| &**b)),
            Expr::Continue(_) => Ok(()),
            Expr::Block(b) => {
                if let Some(l) = &b.label {
                    return Err(self.refuse(ctx, "a labelled block".into(), l.span(), "no labels"));
                }
                self.block(ctx, &b.block, scope, found)
            }
            Expr::If(i) => {
                scope.locals.push(Vec::new());
                let r = (|| {
                    self.expr(ctx, &i.cond, scope, found)?;
                    self.block(ctx, &i.then_branch, scope, found)
                })();
                scope.locals.pop();
                r?;
                match &i.else_branch {
                    Some((_, e)) => self.expr(ctx, e, scope, found),
                    None => Ok(()),
                }
            }
            Expr::Let(l) => {
                self.expr(ctx, &l.expr, scope, found)?;
                self.pat(ctx, &l.pat, scope, found)
            }
            Expr::Match(m) => {
                self.expr(ctx, &m.expr, scope, found)?;
                for arm in &m.arms {
                    self.attrs(ctx, &arm.attrs)?;
                    scope.locals.push(Vec::new());
                    let r = (|| {
                        self.pat(ctx, &arm.pat, scope, found)?;
                        self.expr(ctx, &arm.body, scope, found)
                    })();
                    scope.locals.pop();
                    r?;
                }
                Ok(())
            }
            Expr::ForLoop(f) => {
                if let Some(l) = &f.label {
                    return Err(self.refuse(ctx, "a labelled loop".into(), l.span(), "no labels"));
                }
                if !constant_iterable(&f.expr) {
                    return Err(self.refuse(
                        ctx,
                        format!("the loop over `{}`", quote::ToTokens::to_token_stream(&*f.expr)),
                        f.expr.span(),
                        "loop over a range with constant ends (literals, constants, `.len()`) or over a slice or \
                         array (`for x in prev`, `prev.iter()`)",
                    ));
                }
                self.expr(ctx, &f.expr, scope, found)?;
                scope.locals.push(Vec::new());
                let r = (|| {
                    self.pat(ctx, &f.pat, scope, found)?;
                    self.block(ctx, &f.body, scope, found)
                })();
                scope.locals.pop();
                r
            }
            Expr::Call(c) => {
                match &*c.func {
                    Expr::Path(p) => {
                        self.attrs(ctx, &p.attrs)?;
                        self.path_value(ctx, p.qself.as_ref(), &p.path, p.span(), scope, found, true)?
                    }
                    other => {
                        return Err(self.refuse(
                            ctx,
                            format!("the call of `{}`", quote::ToTokens::to_token_stream(other)),
                            other.span(),
                            "call functions by their path",
                        ))
                    }
                }
                each!(&c.args)
            }
            Expr::MethodCall(m) => {
                self.expr(ctx, &m.receiver, scope, found)?;
                let name = m.method.to_string();
                if !METHODS.contains(&name.as_str()) {
                    return Err(self.refuse(
                        ctx,
                        format!("the method `.{name}()`"),
                        m.method.span(),
                        "call only the `Float` trait's methods on `T` (and `unwrap`, `expect`, `len`, `iter` and the \
                         like of `Option` and slices); the crate's own methods are not followed: make them free \
                         functions",
                    ));
                }
                if let Some((file, l)) = self.crate_methods.get(&name) {
                    return Err(Refusal {
                        construct: format!("the method `.{name}()`, which the crate also defines"),
                        file: file.clone(),
                        line: *l,
                        function: ctx.function.clone(),
                        fix: "rename the crate's method: a call by this name could run it instead of the library's"
                            .into(),
                    });
                }
                if let Some(t) = &m.turbofish {
                    self.angle_args(ctx, t, scope, found)?;
                }
                each!(&m.args)
            }
            Expr::Path(p) => self.path_value(ctx, p.qself.as_ref(), &p.path, p.span(), scope, found, false),
            Expr::Cast(c) => {
                let prim = matches!(&*c.ty, Type::Path(tp) if tp.qself.is_none() && tp.path.segments.len() == 1
                    && PRIMITIVES.contains(&tp.path.segments[0].ident.to_string().as_str()));
                if !prim {
                    return Err(self.refuse(
                        ctx,
                        format!("the cast `as {}`", quote::ToTokens::to_token_stream(&*c.ty)),
                        c.as_token.span(),
                        "`as` only between primitive numbers (a generic `T` cannot be cast; convert it with \
                         `to_f64()` / `T::from`)",
                    ));
                }
                self.expr(ctx, &c.expr, scope, found)
            }
            Expr::Closure(c) => {
                if let Some(a) = &c.asyncness {
                    return Err(self.refuse(ctx, "an async closure".into(), a.span(), "plain closures"));
                }
                scope.locals.push(Vec::new());
                let r = (|| {
                    for p in &c.inputs {
                        self.pat(ctx, p, scope, found)?;
                    }
                    if let syn::ReturnType::Type(_, t) = &c.output {
                        self.ty(ctx, t, scope, found)?;
                    }
                    self.expr(ctx, &c.body, scope, found)
                })();
                scope.locals.pop();
                r
            }
            Expr::Struct(s) => {
                self.path_value(ctx, s.qself.as_ref(), &s.path, s.span(), scope, found, false)
                    .or_else(|r| {
                        // `Params { .. }` is a type, not a value path.
                        let segs = segments(&s.path);
                        match self.resolve(ctx.module, &segs, scope) {
                            Res::External(e) if e == "portcheck_float::Params" => Ok(()),
                            _ => Err(r),
                        }
                    })?;
                for f in &s.fields {
                    self.attrs(ctx, &f.attrs)?;
                    self.expr(ctx, &f.expr, scope, found)?;
                }
                each!(s.rest.iter().map(|b| &**b))
            }
            Expr::Macro(m) => self.mac(ctx, &m.mac, scope, found),
            Expr::Unsafe(u) => Err(self.refuse(
                ctx,
                "an `unsafe` block".into(),
                u.unsafe_token.span(),
                "write the controller without `unsafe` (what unsafe code does to memory, or with the type, is not \
                 modelled by the enclosure types)",
            )),
            Expr::While(w) => Err(self.refuse(
                ctx,
                "a `while` loop".into(),
                w.while_token.span(),
                "loop over a range with constant ends (`for i in 0..N`)",
            )),
            Expr::Loop(l) => Err(self.refuse(
                ctx,
                "a `loop`".into(),
                l.loop_token.span(),
                "loop over a range with constant ends (`for i in 0..N`)",
            )),
            other => Err(self.refuse(
                ctx,
                format!("the expression `{}`", short(&quote::ToTokens::to_token_stream(other).to_string())),
                other.span(),
                "reached code may use arithmetic, comparisons, `let`, `if`, `match`, loops over constants, calls of \
                 the crate's functions and the `Float` operations (`cargo portcheck docs metadata`)",
            )),
        }
    }
}
