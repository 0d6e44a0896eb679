//! Signatures, generics, bounds, attributes and types of reached items
//! against the allow-list.

use super::*;

impl Crate {
    pub(super) fn refuse(&self, ctx: &Ctx, construct: String, span: Span, fix: &str) -> Refusal {
        Refusal {
            construct,
            file: ctx.file.to_path_buf(),
            line: line(span),
            function: ctx.function.clone(),
            fix: fix.into(),
        }
    }

    pub(super) fn attrs(&self, ctx: &Ctx, attrs: &[syn::Attribute]) -> Result<(), Refusal> {
        for a in attrs {
            let n = attr_name(a);
            if !ATTRIBUTES.contains(&n.as_str()) {
                return Err(self.refuse(
                    ctx,
                    format!("the attribute `#[{}]`", path_string(a.path())),
                    a.span(),
                    "reached code may carry only `doc`, `inline`, lint and `must_use` attributes (`cfg` would \
                     make the checked build differ from the shipped one, other attributes can rewrite the code)",
                ));
            }
        }
        Ok(())
    }

    pub(super) fn check_sig(
        &mut self,
        ctx: &Ctx,
        attrs: &[syn::Attribute],
        sig: &syn::Signature,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        self.attrs(ctx, attrs)?;
        if let syn::Safety::Unsafe(t) = &sig.safety {
            return Err(self.refuse(
                ctx,
                "an `unsafe fn`".into(),
                t.span(),
                "write the controller without `unsafe`",
            ));
        }
        if let Some(a) = &sig.abi {
            return Err(self.refuse(
                ctx,
                "an `extern` function".into(),
                a.span(),
                "a foreign function is not Rust the enclosure types run; call it from C and check it as a C controller",
            ));
        }
        if let Some(a) = &sig.asyncness {
            return Err(self.refuse(
                ctx,
                "an `async fn`".into(),
                a.span(),
                "the entry point and its helpers are plain functions",
            ));
        }
        if let Some(v) = &sig.variadic {
            return Err(self.refuse(ctx, "a variadic function".into(), v.span(), "no variadics"));
        }
        self.generics(ctx, &sig.generics, scope, found)?;
        for arg in &sig.inputs {
            match arg {
                syn::FnArg::Typed(pt) => {
                    self.attrs(ctx, &pt.attrs)?;
                    self.ty(ctx, &pt.ty, scope, found)?;
                    self.pat(ctx, &pt.pat, scope, found)?;
                }
                syn::FnArg::Receiver(r) => {
                    return Err(self.refuse(
                        ctx,
                        "a method (`self` receiver)".into(),
                        r.span(),
                        "reached code is free functions of the crate",
                    ))
                }
            }
        }
        if let syn::ReturnType::Type(_, t) = &sig.output {
            self.ty(ctx, t, scope, found)?;
        }
        Ok(())
    }

    pub(super) fn generics(
        &mut self,
        ctx: &Ctx,
        g: &syn::Generics,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        for p in &g.params {
            match p {
                syn::GenericParam::Type(t) => {
                    scope.generics.push(t.ident.to_string());
                }
                syn::GenericParam::Lifetime(_) => {}
                syn::GenericParam::Const(c) => {
                    scope.generics.push(c.ident.to_string());
                }
            }
        }
        for p in &g.params {
            match p {
                syn::GenericParam::Type(t) => {
                    self.attrs(ctx, &t.attrs)?;
                    for b in &t.bounds {
                        self.bound(ctx, b)?;
                    }
                    if let Some(d) = &t.default {
                        self.ty(ctx, &d.1, scope, found)?;
                    }
                }
                syn::GenericParam::Const(c) => self.ty(ctx, &c.ty, scope, found)?,
                syn::GenericParam::Lifetime(_) => {}
            }
        }
        if let Some(w) = &g.where_clause {
            for p in &w.predicates {
                match p {
                    syn::WherePredicate::Type(t) => {
                        self.ty(ctx, &t.bounded_ty, scope, found)?;
                        for b in &t.bounds {
                            self.bound(ctx, b)?;
                        }
                    }
                    syn::WherePredicate::Lifetime(_) => {}
                    other => {
                        return Err(self.refuse(
                            ctx,
                            "a `where` predicate".into(),
                            other.span(),
                            "bound the generic parameters with `Float`",
                        ))
                    }
                }
            }
        }
        Ok(())
    }

    pub(super) fn bound(&self, ctx: &Ctx, b: &syn::TypeParamBound) -> Result<(), Refusal> {
        match b {
            syn::TypeParamBound::Trait(t) => {
                let p = path_string(&t.path);
                let last = t
                    .path
                    .segments
                    .last()
                    .map(|s| s.ident.to_string())
                    .unwrap_or_default();
                let args_ok = t
                    .path
                    .segments
                    .iter()
                    .all(|s| matches!(s.arguments, syn::PathArguments::None));
                let res = self.resolve_relative(ctx.module, &segments(&t.path), 0);
                let ok = args_ok
                    && BOUNDS.contains(&last.as_str())
                    && match res {
                        Res::External(e) => {
                            external_allowed(&e)
                                || BOUNDS.contains(&e.as_str())
                                || e.ends_with(&last)
                                    && (e.starts_with("std::") || e.starts_with("core::"))
                                    && last != "Float"
                        }
                        _ => false,
                    };
                if !ok {
                    return Err(self.refuse(
                        ctx,
                        format!("the bound `{p}`"),
                        t.span(),
                        "bound generic parameters only by `Float` (and `Copy`, `Clone`, `PartialEq`, `PartialOrd`): \
                         other traits give operations the enclosure types do not model (`Any`, `Debug`, ...)",
                    ));
                }
                Ok(())
            }
            syn::TypeParamBound::Lifetime(_) => Ok(()),
            other => Err(self.refuse(
                ctx,
                "a bound".into(),
                other.span(),
                "bound generic parameters only by `Float`",
            )),
        }
    }

    pub(super) fn ty(
        &mut self,
        ctx: &Ctx,
        t: &Type,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match t {
            Type::Array(a) => {
                self.ty(ctx, &a.elem, scope, found)?;
                let mut s = scope.clone();
                self.expr(ctx, &a.len, &mut s, found)
            }
            Type::Group(g) => self.ty(ctx, &g.elem, scope, found),
            Type::Paren(p) => self.ty(ctx, &p.elem, scope, found),
            Type::Reference(r) => self.ty(ctx, &r.elem, scope, found),
            Type::Slice(s) => self.ty(ctx, &s.elem, scope, found),
            Type::Tuple(tt) => {
                for e in &tt.elems {
                    self.ty(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Type::Infer(_) | Type::Never(_) => Ok(()),
            Type::Path(p) if p.qself.is_none() => {
                for s in &p.path.segments {
                    self.generic_args(ctx, &s.arguments, scope, found)?;
                }
                let segs = segments(&p.path);
                if segs.len() == 1 && PRIMITIVES.contains(&segs[0].as_str()) {
                    return Ok(());
                }
                match self.resolve(ctx.module, &segs, scope) {
                    Res::Generic => Ok(()),
                    Res::Crate(m, n, Def::Struct | Def::Enum) => {
                        self.use_type(ctx, &m, &n, scope, found)
                    }
                    Res::External(e) if external_allowed(&e) => Ok(()),
                    _ => Err(self.refuse(
                        ctx,
                        format!("the type `{}`", path_string(&p.path)),
                        p.span(),
                        "reached code may use `T`, primitives, `Params`, `Option`, arrays, slices, tuples, \
                         references and the crate's plain structs and enums (no `Cell`, `RefCell`, atomics, \
                         `Box<dyn ..>`, `Any`, ...)",
                    )),
                }
            }
            other => Err(self.refuse(
                ctx,
                format!("the type `{}`", quote::ToTokens::to_token_stream(other)),
                other.span(),
                "no trait objects (`dyn`), `impl Trait`, raw pointers, function pointers or macro types in reached \
                 code",
            )),
        }
    }

    pub(super) fn use_type(
        &mut self,
        ctx: &Ctx,
        m: &[String],
        n: &str,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        if !self.used_types.insert((m.to_vec(), n.to_string())) {
            return Ok(());
        }
        let file = self.module_file(m);
        let item = self.items_named(m, n).first().map(|i| (*i).clone());
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(n.to_string());
        let tctx = Ctx {
            module: m,
            file: &file,
            function: full.join("::"),
        };
        let (attrs, generics, fields): (Vec<syn::Attribute>, syn::Generics, Vec<syn::Field>) =
            match item {
                Some(Item::Struct(s)) => (s.attrs, s.generics, s.fields.into_iter().collect()),
                Some(Item::Enum(e)) => (
                    e.attrs,
                    e.generics,
                    e.variants
                        .into_iter()
                        .flat_map(|v| v.fields.into_iter())
                        .collect(),
                ),
                _ => return Ok(()),
            };
        let _ = ctx;
        for a in &attrs {
            if a.path().is_ident("derive") {
                let list = a
                    .parse_args_with(Punctuated::<syn::Path, syn::Token![,]>::parse_terminated)
                    .map_err(|_| {
                        self.refuse(
                            &tctx,
                            "a `derive`".into(),
                            a.span(),
                            "derive standard traits",
                        )
                    })?;
                for d in list {
                    let last = d
                        .segments
                        .last()
                        .map(|s| s.ident.to_string())
                        .unwrap_or_default();
                    if !DERIVES.contains(&last.as_str()) {
                        return Err(self.refuse(
                            &tctx,
                            format!("`#[derive({})]`", path_string(&d)),
                            d.span(),
                            "reached crate types may derive only Clone, Copy, Debug, PartialEq, Eq, PartialOrd, \
                             Ord, Hash, Default (other derives generate code the checker does not see)",
                        ));
                    }
                }
            } else {
                self.attrs(&tctx, std::slice::from_ref(a))?;
            }
        }
        let mut s = Scope::default();
        s.locals.push(Vec::new());
        let _ = scope;
        let mut f2 = Found::default();
        self.generics(&tctx, &generics, &mut s, &mut f2)?;
        for f in &fields {
            self.attrs(&tctx, &f.attrs)?;
            self.ty(&tctx, &f.ty, &s, &mut f2)?;
        }
        found.fns.extend(f2.fns);
        found.consts.extend(f2.consts);
        Ok(())
    }

    pub(super) fn generic_args(
        &mut self,
        ctx: &Ctx,
        a: &syn::PathArguments,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match a {
            syn::PathArguments::None => Ok(()),
            syn::PathArguments::AngleBracketed(ab) => self.angle_args(ctx, ab, scope, found),
            syn::PathArguments::Parenthesized(p) => Err(self.refuse(
                ctx,
                "a `Fn(..)` type".into(),
                p.span(),
                "no function traits in reached code",
            )),
        }
    }

    pub(super) fn angle_args(
        &mut self,
        ctx: &Ctx,
        ab: &syn::AngleBracketedGenericArguments,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        for g in &ab.args {
            match g {
                syn::GenericArgument::Type(t) => self.ty(ctx, t, scope, found)?,
                syn::GenericArgument::Lifetime(_) => {}
                syn::GenericArgument::Const(e) => {
                    let mut s = scope.clone();
                    self.expr(ctx, e, &mut s, found)?
                }
                other => {
                    return Err(self.refuse(
                        ctx,
                        "a generic argument".into(),
                        other.span(),
                        "generic arguments are types",
                    ))
                }
            }
        }
        Ok(())
    }
}
